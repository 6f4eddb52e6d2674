"""The parameters of running nodes, read through their standard parameter services.

Every rclpy node offers ``~/list_parameters`` and ``~/get_parameters`` (rcl_interfaces). The recorder
asks each node of the graph once, when it appears (``NodeParameterCapture``, non-blocking, driven by
the recorder's discovery timer), and stores the answers in the bag; ``leg_drop`` and the recorder's
start-up read single values with ``fetch_parameters`` (blocking, bounded). ``trial_parameters_from_nodes``
turns the answers into the layout drop_trial writes (``supervisor.resolved_parameters``), so
trial_report reads a manual trial's rig exactly like drop_trial's.
"""
from __future__ import annotations

import time
from typing import Callable

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python

LIST_DEPTH_RECURSIVE = 0


def full_name(name: str, namespace: str) -> str:
    return f'{namespace.rstrip("/")}/{name}'


class _Query:
    """list_parameters, then get_parameters, of one node; ``values`` once both answered."""

    def __init__(self, node, target: str):
        self.node, self.target = node, target
        self._list = node.create_client(ListParameters, f'{target}/list_parameters')
        self._get = node.create_client(GetParameters, f'{target}/get_parameters')
        self._future = None
        self._names: list[str] | None = None
        self.values: dict | None = None

    def poll(self) -> bool:
        """Advance without blocking; True once done (values set, clients destroyed)."""
        if self.values is not None:
            return True
        if self._future is None:
            if not (self._list.service_is_ready() and self._get.service_is_ready()):
                return False
            self._future = self._list.call_async(ListParameters.Request(prefixes=[],
                                                                        depth=LIST_DEPTH_RECURSIVE))
            return False
        if not self._future.done():
            return False
        if self._names is None:
            self._names = sorted(self._future.result().result.names)
            self._future = self._get.call_async(GetParameters.Request(names=self._names))
            return False
        answer = self._future.result().values
        self.values = {n: parameter_value_to_python(v) for n, v in zip(self._names, answer)}
        self.close()
        return True

    def close(self) -> None:
        for client in (self._list, self._get):
            if client is not None:
                self.node.destroy_client(client)
        self._list = self._get = None


class NodeParameterCapture:
    """Asks every node that appears in the graph for all its parameters, once.

    ``poll()`` from a timer; ``values`` is {'/node': {name: value}} of the nodes that answered so far,
    ``waiting`` the nodes asked that have not (yet). Nodes named in ``skip`` (full names) and hidden
    nodes (a leading underscore) are left alone.
    """

    def __init__(self, node, skip: tuple[str, ...] = (), on_capture: Callable[[str], None] | None = None):
        self.node = node
        self.skip = set(skip)
        self.on_capture = on_capture
        self.values: dict[str, dict] = {}
        self._queries: dict[str, _Query] = {}

    @property
    def waiting(self) -> list[str]:
        return sorted(self._queries)

    def poll(self) -> None:
        for name, namespace in self.node.get_node_names_and_namespaces():
            target = full_name(name, namespace)
            if name.startswith('_') or target in self.skip or target in self.values or target in self._queries:
                continue
            self._queries[target] = _Query(self.node, target)
        for target, query in list(self._queries.items()):
            if query.poll():
                del self._queries[target]
                self.values[target] = query.values
                if self.on_capture is not None:
                    self.on_capture(target)

    def capture_local(self, node) -> None:
        """A node of this process (a composition): its parameters read directly, in the form the services
        give. (Through its services from a recorder in the same process the answers came only after
        seconds of the loop's executor turns, or not before a short trial ended.)"""
        target = node.get_fully_qualified_name()
        if target in self.skip or target in self.values:
            return
        self.values[target] = {name: parameter_value_to_python(parameter.get_parameter_value())
                               for name, parameter in sorted(node.get_parameters_by_prefix('').items())}
        if self.on_capture is not None:
            self.on_capture(target)

    def close(self) -> None:
        for query in self._queries.values():
            query.close()
        self._queries.clear()


def fetch_parameters(node, target: str, spin_once: Callable[[], None], timeout: float) -> dict | None:
    """All parameters of node ``target`` ('/buffer_controller'), or None if it did not answer in time.
    ``spin_once`` turns the executor that ``node`` is in."""
    query = _Query(node, target)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if query.poll():
                return query.values
            spin_once()
        return None
    finally:
        query.close()


def trial_parameters_from_nodes(values: dict[str, dict]) -> dict:
    """{'/node': {name: value}} of the running loop -> the layout of drop_trial's trial_parameters.json
    (``leg``, ``sim``, ``force_sensor``, ``buffer_controller``: each node's values of its specs)."""
    from force_sensor_driver.parameters import CALIBRATION_PARAMS
    from leg_buffer_control.parameters import BUFFER_CONTROLLER_PARAMS
    from leg_common.leg_config import LEG_PARAMS
    from leg_sim_bridge.parameters import SIM_PARAMS

    def section(node: str, specs) -> dict:
        given = values.get(node) or {}
        return {spec.name: given[spec.name] for spec in specs if spec.name in given}

    bridge, controller = values.get('/leg_sim_bridge') or {}, values.get('/buffer_controller') or {}
    out = {
        'strategy': controller.get('strategy'),
        'drop_height': bridge.get('drop.height'),
        'params_files': [],
        'source': 'the running nodes\' parameter services',
        'leg': section('/leg_sim_bridge', LEG_PARAMS) or section('/buffer_controller', LEG_PARAMS),
        'sim': section('/leg_sim_bridge', SIM_PARAMS),
        'force_sensor': section('/force_sensor_driver', CALIBRATION_PARAMS),
        'buffer_controller': section('/buffer_controller', BUFFER_CONTROLLER_PARAMS),
    }
    return {k: v for k, v in out.items() if v not in ({}, None)}


def running_trial(node, timeout: float) -> tuple[str | None, float | None]:
    """(the running buffer_controller's strategy, the running bridge's drop.height), each None if that
    node did not answer within ``timeout``. For a node not yet in an executor."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        def ask(target: str, name: str):
            values = fetch_parameters(node, target, lambda: executor.spin_once(timeout_sec=0.02), timeout)
            return (values or {}).get(name)
        return ask('/buffer_controller', 'strategy'), ask('/leg_sim_bridge', 'drop.height')
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.1)
