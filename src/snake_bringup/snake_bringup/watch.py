"""The bring-up's view of the running graph through rclpy: /diagnostics, endpoints, gait/start.

A node (``bringup``, in the graph's namespace) spun in a thread of the bring-up process. It
keeps the latest /diagnostics status of each node of the namespace, so the bring-up knows
from the graph itself, never from log text, what the recorder records and what the planner
is doing.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable, Mapping

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from snake_msgs_py import contract, qos

NODE_NAME = 'bringup'
MAX_STATUSES = 64     # statuses kept (one per node task of the namespace)
MAX_VALUES = 200      # key/values kept per status


@dataclass(frozen=True)
class Status:
    """One node's latest /diagnostics status."""

    name: str
    level: int
    message: str
    values: Mapping[str, str] = field(default_factory=dict)


def _level(raw: object) -> int:
    return int.from_bytes(raw, 'little') if isinstance(raw, bytes) else int(raw)  # type: ignore[call-overload]


class GraphWatch:
    """Watches one namespace's graph from inside the bring-up process; ``close()`` when done."""

    def __init__(self, namespace: str, domain_id: int | None = None,
                 on_change: Callable[[], None] | None = None) -> None:
        self.namespace = namespace
        # Status names are '<fully qualified node name>: <task>', e.g. '/snake/recorder: recorder'.
        self._prefix = namespace.rstrip('/') + '/'
        self._on_change = on_change
        self._lock = threading.Lock()
        self._statuses: dict[str, Status] = {}
        self.context = rclpy.Context()
        # The bring-up handles SIGINT/SIGTERM itself: it stops the nodes in order first.
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(NODE_NAME, namespace=namespace, context=self.context)
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      qos.DIAGNOSTICS)
        self._start = self.node.create_client(Trigger, contract.GAIT_START)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name='graph-watch', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        changed = False
        with self._lock:
            for st in msg.status[:MAX_STATUSES]:
                name = str(st.name)
                if not name.startswith(self._prefix):
                    continue
                if name not in self._statuses and len(self._statuses) >= MAX_STATUSES:
                    continue
                values = {str(kv.key): str(kv.value) for kv in st.values[:MAX_VALUES]}
                self._statuses[name] = Status(name, _level(st.level), str(st.message), values)
                changed = True
        if changed and self._on_change is not None:
            self._on_change()

    def status(self, node: str) -> Status | None:
        """The latest status of node ``node`` (e.g. 'gait_planner') in the namespace, if any."""
        head = f'{self._prefix}{node}:'
        with self._lock:
            for name, st in self._statuses.items():
                if name.startswith(head):
                    return st
        return None

    def recorded(self, topic: str) -> int:
        """Messages the recorder reports having written on ``topic`` (full name), 0 if none."""
        st = self.status('recorder')
        try:
            return int(st.values.get(topic, '0')) if st is not None else 0
        except ValueError:
            return 0

    def subscribers(self, topic: str) -> set[str]:
        """Fully qualified names of the nodes with a subscription on ``topic``."""
        return {f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.node.get_subscriptions_info_by_topic(topic)}

    def start_gait(self, timeout_s: float) -> tuple[bool, str]:
        """Call gait/start, resent while unanswered; (started, the planner's reply)."""
        from snake_msgs_py.runtime.deadline import call_service
        try:
            reply = call_service(self._start, Trigger.Request(), 'a reply from gait/start',
                                 timeout_s=timeout_s)
        except TimeoutError as err:
            return False, str(err)
        message = str(reply.message)
        # A resent request may find the gait already started by the first one.
        return bool(reply.success) or 'already running' in message, message

    def close(self) -> None:
        """Stop spinning and leave the graph."""
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5)
