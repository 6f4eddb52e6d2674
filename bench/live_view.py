#!/usr/bin/env python3
"""The live view during real drop trials: leg_foxglove + a Foxglove-protocol WebSocket client while
drop_trial runs its node set on the same domain. Per channel: messages the client received against
the messages the bag recorded; the peak force the viewer saw against the report's; the trial peaks
with the viewer running against the baseline (the viewer must not disturb the loop).

    scripts/bench bench/live_view.py [--strategies none,velocity_planning]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import threading
import time

import yaml
from mcap_ros2._dynamic import generate_dynamic
from websockets.sync.client import connect

sys.path.insert(0, os.path.dirname(__file__))
from bench_support import write_results  # noqa: E402

from leg_common.testing import NodeProcess, next_domain_id, ros_env, wait_until  # noqa: E402

BASELINE = {'none': 1756.6, 'velocity_planning': 598.3, 'vmc': 974.4, 'sigmoid': 596.2,
            'min_peak_force': 311.9}
FORCE_TOPICS = ('/foot_force', '/sim/foot_contact_wrench')


class Client(threading.Thread):
    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.counts, self.peaks, self.channels = port, {}, {}, {}
        self.stop = threading.Event()
        self.ready = threading.Event()

    def run(self):
        with connect(f'ws://127.0.0.1:{self.port}', subprotocols=['foxglove.sdk.v1']) as socket:
            topics, decoders = {}, {}
            while not self.stop.is_set():
                try:
                    frame = socket.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    operation = json.loads(frame)
                    if operation.get('op') == 'advertise':
                        subscriptions = []
                        for channel in operation['channels']:
                            sid = len(topics) + 1
                            topics[sid] = channel['topic']
                            if channel['topic'] in FORCE_TOPICS:
                                decoders[sid] = generate_dynamic(channel['schemaName'],
                                                                 channel['schema'])[channel['schemaName']]
                            subscriptions.append({'id': sid, 'channelId': channel['id']})
                        socket.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))
                        self.ready.set()
                    continue
                sid = struct.unpack_from('<I', frame, 1)[0]
                topic = topics[sid]
                self.counts[topic] = self.counts.get(topic, 0) + 1
                if sid in decoders:
                    force = decoders[sid](bytes(frame[13:])).wrench.force.z
                    self.peaks[topic] = max(self.peaks.get(topic, float('-inf')), force)


def bag_counts(run_dir: str) -> dict[str, int]:
    counts: dict[str, int] = {}
    for path in glob.glob(os.path.join(run_dir, '*', 'metadata.yaml')):
        info = yaml.safe_load(open(path))['rosbag2_bagfile_information']
        for topic in info['topics_with_message_count']:
            name = topic['topic_metadata']['name']
            counts[name] = counts.get(name, 0) + topic['message_count']
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--strategies', default='none,velocity_planning')
    args = parser.parse_args()
    work = tempfile.mkdtemp(prefix='live_view_')
    domain = next_domain_id()
    env = ros_env(domain, os.path.join(work, 'ros'))
    viewer = NodeProcess(['leg_foxglove', '--ros-args', '-p', 'port:=0'], env, os.path.join(work, 'viewer.log'))
    found = []
    wait_until(lambda: found.extend(re.findall(r'ws://127\.0\.0\.1:(\d+)', viewer.output())) or bool(found), 30)
    client = Client(int(found[0]))
    client.start()
    client.ready.wait(20)
    start = time.monotonic()
    trial = subprocess.run(['drop_trial', '--strategies', args.strategies, '--output', work,
                            '--domain-base', str(domain)], env=env, capture_output=True, text=True)
    wall = time.monotonic() - start
    time.sleep(1.0)
    client.stop.set()
    client.join(5)
    viewer_code = viewer.stop()
    if trial.returncode != 0:
        print(trial.stdout[-3000:], trial.stderr[-3000:])
        sys.exit(1)
    (run_dir,) = [d for d in glob.glob(os.path.join(work, '*_drop_trial'))]
    summary = json.load(open(os.path.join(run_dir, 'summary.json')))
    recorded = bag_counts(run_dir)
    rows = []
    for topic in sorted(set(recorded) | set(client.counts)):
        received, in_bags = client.counts.get(topic, 0), recorded.get(topic)
        rows.append({'channel': topic, 'received by the client': received,
                     'recorded in the bags': '-' if in_bags is None else in_bags,
                     'received / recorded': '-' if not in_bags else f'{received / in_bags:.3f}'})
    trials = {t['strategy']: t['peak_force'] for t in summary['trials']}
    notes = (f'scripts/bench bench/live_view.py --strategies {args.strategies}; drop_trial wall {wall:.1f} s; '
             f'viewer exit {viewer_code}; peak contact force with the viewer running: '
             + ', '.join(f'{s} {f:.1f} N ({f / BASELINE[s] - 1:+.2%} vs baseline)' for s, f in trials.items()
                         if s in BASELINE)
             + '; largest force the client saw: '
             + ', '.join(f'{t} {v:.1f} N' for t, v in client.peaks.items()))
    print(notes)
    path = write_results('live_view', 'Live view (leg_foxglove) during drop trials',
                         ['channel', 'received by the client', 'recorded in the bags', 'received / recorded'],
                         rows, notes, extra={'peaks': trials, 'client_peaks': client.peaks})
    print(open(path).read())


if __name__ == '__main__':
    main()
