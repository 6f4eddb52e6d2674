"""The trial supervisor's service calls: an answer that never arrives does not fail a trial whose effect
was seen. Seen on 2026-12-17: a realtime bridge under a CPU load released the leg (its log and the bag
show the drop) while the answer to the drop call never reached drop_trial in 30 s, and the trial failed
"timed out after 30 s waiting for leg_sim_bridge drop". Real nodes, a real trial; only the answer is
thrown away, by the test's supervisor."""
from __future__ import annotations

from leg_common.processes import lease_domains
from leg_drop_trials.supervisor import TrialSupervisor, TrialSpec

DURATION = 0.3     # sim time after the release [s]: enough for the touchdown (100 mm falls in 0.14 s)


class DropAnswerLost(TrialSupervisor):
    """Sends the drop to the real bridge but forgets the request at once, so its answer arrives for
    nobody; the supervisor then waits on a client no server answers."""

    def _call(self, client, what, **options):
        if client is not self._drop:
            return super()._call(client, what, **options)
        client.remove_pending_request(client.call_async(self._Trigger.Request()))
        self.drop_sent = True
        return super()._call(self._node.create_client(self._Trigger, '/nobody/answers_this'), what,
                             **options)


def test_a_drop_whose_answer_is_lost_completes_on_the_release_seen(tmp_path):
    lease = lease_domains(1, range(150, 200))
    messages = []
    try:
        spec = TrialSpec(0, 'velocity_planning', 0.1, (), DURATION)
        supervisor = DropAnswerLost(spec, str(tmp_path), lease.domain_ids[0],
                                    lambda _spec, text: messages.append(text))
        bag = supervisor.run()
    finally:
        lease.release()
    assert supervisor.drop_sent and supervisor.unanswered_calls == 1
    # drop_trial's progress line reads as for an answered call (tests and users look for "released at").
    assert any(m.startswith('dropped: released at t=') and 'not answered' in m for m in messages), messages
    assert supervisor.released_at is not None and bag.startswith(str(tmp_path))


def test_a_wait_that_times_out_names_what_the_graph_shows(tmp_path):
    """A node set that never connects (seen under a CPU load in the two-host discovery-server mode: the
    nodes ran and subscribed, drop_trial's graph never showed them) is reported with the nodes this
    process discovered and each subscription it lacks: a discovery failure reads as one."""
    from leg_drop_trials.trial_nodes import SIM_TRIAL_NODES
    lease = lease_domains(1, range(150, 200))
    try:
        supervisor = TrialSupervisor(TrialSpec(0, 'velocity_planning', 0.1, (), DURATION), str(tmp_path),
                                     lease.domain_ids[0], lambda _spec, text: None)
        supervisor._open_ros()
        try:
            driver = next(n for n in SIM_TRIAL_NODES if n.executable == 'force_sensor_driver')
            seen = supervisor._graph_seen([driver])
        finally:
            supervisor._close_ros()
    finally:
        lease.release()
    assert seen.startswith('nodes discovered: [') and 'force_sensor_driver' not in seen.split(';')[0]
    assert all(f'force_sensor_driver on {topic}' in seen for topic in driver.listens), seen
