"""ROS 2 node ``fleet``: many arms in one process (``ros2 run twor_sim fleet_node``), rclpy's
stand-in for a component container.

It hosts ``arms`` arms in the namespaces ``arm{k}`` (k from ``first_arm``), each a
``simulator`` and (unless ``controller`` is ``none``) its controller node, each the same node
reading its parameters as when run alone, with its own ``clock``. All run on one executor and
share one physics thread and one subscription thread. An invalid parameter of the fleet or of
any hosted node ends the process with the reason (naming the node) and exit status 2.
Parameters: docs/interface.md, node ``fleet``.
"""

from __future__ import annotations

from rclpy.node import Node

from ..names import COMPUTED_TORQUE, FLEET, GRAVITY_COMPENSATION, SIMULATOR, arm_namespace
from ..sim.physics_thread import PhysicsThread
from .params.binding import ConfigurationError, ParameterBinding
from .params.fleet import FLEET_CONTROLLERS, SPECS, FleetConfig, build_config
from .process import signals
from .process.runtime import register_stop
from .process.subscription_thread import SubscriptionThread

__all__ = ["FleetNode", "FleetConfig", "FLEET_CONTROLLERS", "SPECS", "main"]

def _controller_class(controller: str):
    if controller == GRAVITY_COMPENSATION:
        from .gravity_compensation_node import GravityCompensationNode

        return GravityCompensationNode
    if controller == COMPUTED_TORQUE:
        from .computed_torque_node import ComputedTorqueNode

        return ComputedTorqueNode
    return None


class FleetNode(Node):
    """The ``fleet`` node and the arms it hosts (:attr:`nodes`: every hosted node, to add
    to the executor that spins this one). ``kwargs`` go to :class:`rclpy.node.Node`
    (context, parameter_overrides, namespace, ...); the hosted nodes read the context's
    arguments. Raises :class:`ConfigurationError` (naming the node) for invalid parameters
    of the fleet or of any hosted node, having destroyed whatever it had built. The
    physics thread starts with the last arm built (``autostart=False``: :meth:`start`).
    ``simulator_overrides`` / ``controller_overrides``: parameter overrides for every hosted
    simulator / controller (rclpy Parameters; they win over the arguments, as a node's own
    ``parameter_overrides`` do), for in-process drivers such as the demo."""

    def __init__(self, *, node_name: str = FLEET, autostart: bool = True,
                 simulator_overrides=(), controller_overrides=(), **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._nodes: list[Node] = []
        self._overrides = {"simulator": list(simulator_overrides), "controller": list(controller_overrides)}
        self._physics = PhysicsThread(name="twor_sim_fleet_physics")
        self._shared_thread = SubscriptionThread(self.context, "twor_sim_fleet_subscriptions")
        self._shared_thread.start()  # commands and joint_states are taken from each node's start on
        try:
            self._binding = ParameterBinding(self, SPECS, build_config)
            self.config: FleetConfig = self._binding.config
            self._build_arms()
            self._align_timers()
        except ConfigurationError:
            self._destroy_all()
            super().destroy_node()  # never half-start: leave nothing in the ROS graph
            raise
        first, last = self.config.indices[0], self.config.indices[-1]
        where = self._arm_ns(first) if first == last else f"{self._arm_ns(first)} ... {self._arm_ns(last)}"
        self.get_logger().info(f"hosting {self.config.arms} arm{'s' if self.config.arms > 1 else ''} "
                               f"({self.config.controller} controller) in {where}, "
                               "one executor, one physics thread, one subscription thread")
        register_stop(self, self.stop, ask=self._ask_stop)  # the runtime's stop order: first
        if autostart:
            self.start()

    def _arm_ns(self, k: int) -> str:
        return f"{self.get_namespace().rstrip('/')}/{arm_namespace(k)}"

    def _hosted(self, cls, name: str, k: int, **kwargs):
        """A hosted node ``name`` of arm ``k``: its own rules pin its name and namespace and
        give it the arm's own clock; everything else comes from the process's arguments."""
        ns = self._arm_ns(k)
        rules = ["--ros-args", "-r", f"__node:={name}", "-r", f"__ns:={ns}", "-r", "/clock:=clock"]
        try:
            return cls(context=self.context, namespace=ns, cli_args=rules, **kwargs)
        except ConfigurationError as e:
            raise ConfigurationError(f"{ns}/{name}: {e}") from None

    def _build_arms(self) -> None:
        from .simulator_node import SimulatorNode

        controller = _controller_class(self.config.controller)
        for k in self.config.indices:
            if signals.requested():
                return  # a stop while the fleet is still being built (ros2 run): no more arms
            self._nodes.append(self._hosted(SimulatorNode, SIMULATOR, k, physics=self._physics,
                                            subscription_thread=self._shared_thread,
                                            parameter_overrides=self._overrides["simulator"]))
            if controller is not None:
                self._nodes.append(self._hosted(controller, self.config.controller, k,
                                                subscription_thread=self._shared_thread,
                                                parameter_overrides=self._overrides["controller"]))

    def _align_timers(self) -> None:
        """Restart every hosted node's timers (the simulators' 1 Hz diagnostics) together: on
        one phase they fall due at one wake-up of the executor, which rebuilds its wait set
        of every entity of every node at each wake-up (one wake-up per node and period
        otherwise: the executor's cost grew as the square of the arms)."""
        for n in self._nodes:
            for timer in n.timers:
                timer.reset()

    @property
    def nodes(self) -> list[Node]:
        """Every hosted node, arm by arm (simulator, then its controller)."""
        return list(self._nodes)

    @property
    def simulators(self) -> list[Node]:
        return [n for n in self._nodes if n.get_name() == SIMULATOR]

    @property
    def physics(self) -> PhysicsThread:
        return self._physics

    @property
    def failed(self) -> bool:
        """True once an arm's physics failed (its simulator shut the context down)."""
        return any(getattr(n, "failed", False) for n in self._nodes)

    def start(self) -> None:
        self._physics.start()

    @property
    def subscription_thread(self) -> SubscriptionThread:
        return self._shared_thread

    def stop(self) -> None:
        """Stop the physics thread, then the subscription thread (no sample is published, no
        command or joint_states taken, after this returns)."""
        self._physics.stop()
        self._shared_thread.stop()

    def _ask_stop(self) -> None:
        """Ask both shared threads to end, without waiting (the runtime's asks, before any stop)."""
        self._physics.ask_stop()
        self._shared_thread.ask_stop()

    def _destroy_all(self) -> None:
        self.stop()  # first: nothing steps or publishes while the nodes go
        for n in reversed(self._nodes):
            n.destroy_node()
        self._nodes.clear()

    def destroy_node(self) -> None:
        self._destroy_all()
        super().destroy_node()


def main(args=None) -> None:
    """``fleet_node``: :func:`twor_sim.ros.process.runtime.run_nodes` with every hosted node on the
    one executor; the stop order stops the physics thread before any node is destroyed."""
    # The hosted nodes' modules now, while a signal still ends the console script at once
    # (imported while building the arms, a stop asked for during the imports waited for them).
    from . import computed_torque_node, gravity_compensation_node, simulator_node  # noqa: F401
    from .process.runtime import run_nodes

    def make_nodes():
        fleet = FleetNode()
        return [*fleet.nodes, fleet]

    run_nodes(make_nodes, FLEET, args)


if __name__ == "__main__":
    main()
