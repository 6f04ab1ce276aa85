"""The controller on the wall clock against a robot in another process.

* :mod:`pinadapt.realtime.protocol`: the UDP packets of pinadapt's robot server (docs/realtime.md).
* :mod:`pinadapt.realtime.interface`: what a robot offers the loop (:class:`RobotInterface`) and the
  UDP client of the robot server (:class:`UdpRobot`).
* :mod:`pinadapt.realtime.loop`: :func:`run_loop`, the loop with deadline accounting and its overrun policy.
* :mod:`pinadapt.realtime.server`: the loopback robot server (a plant stepped in real time).
* :mod:`pinadapt.realtime.reflexes`: the joint position and velocity limits that stop the arm.

This package sits between the simulation layer (it reuses :mod:`pinadapt.sim.zoh` for the
server's plant and :class:`~pinadapt.sim.result.SimulationResult` for the record) and the
studies that drive it. The loop, the interface, the protocol and the reflexes import no plant: the
controller side never sees the robot's model, only its measurements.
"""
