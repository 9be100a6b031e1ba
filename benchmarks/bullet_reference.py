"""The reference PyBullet work of one control period, for ``bench_bullet.py`` (not part of the package).

:func:`bare_period` makes only the PyBullet calls one :meth:`PyBulletBackend.step` makes, without the
backend's Python logic; :func:`mirror` puts a twin backend in another's joint state, so that the reference
runs in the state an env step just reached while that env's own simulation is left untouched. Both read the
backend's private handles: they are its benchmark's instruments, kept out of the library.
"""

from __future__ import annotations

from edgefollow.envs.bullet import MOTOR_VELOCITY_GAINS, TIP_ORIGIN, ZEROS_6, PyBulletBackend, p


def bare_period(backend: PyBulletBackend) -> None:
    """Only the PyBullet calls one ``backend.step`` makes: joint states, Jacobian, motor command, substeps, sensor.

    The joints keep their current velocities (so the solver does the same work as in a moving step),
    and a zero external force is applied each substep.
    """
    b = backend
    robot, tip, joints, cid = b._robot, b._tip, b._joints, b._cid
    states = p.getJointStates(robot, joints, cid)
    q, qd = [s[0] for s in states], [s[1] for s in states]
    p.calculateJacobian(robot, tip, TIP_ORIGIN, q, qd, qd, cid)
    p.setJointMotorControlArray(
        robot, joints, p.VELOCITY_CONTROL, ZEROS_6, qd, b._forces, ZEROS_6, MOTOR_VELOCITY_GAINS, cid
    )
    pos, ft, world, zero = b._state[0], b._ft, p.WORLD_FRAME, (0.0, 0.0, 0.0)
    apply_force, enable_sensor = p.applyExternalForce, p.enableJointForceTorqueSensor
    step_simulation, link_state = p.stepSimulation, p.getLinkState
    for sensed in b._sensed:  # the loop of step, with its Python lookups hoisted the same way
        apply_force(robot, tip, zero, pos, world, cid)
        if sensed:
            enable_sensor(robot, ft, 1, cid)
        step_simulation(cid)
        link_state(robot, tip, 1, 1, cid)
    p.getJointState(robot, ft, cid)
    p.getMatrixFromQuaternion(b._state[1])
    enable_sensor(robot, ft, 0, cid)


def mirror(twin: PyBulletBackend, original: PyBulletBackend) -> None:
    """Put ``twin``'s arm in the joint state (positions and velocities) of ``original``'s.

    In free space that is the whole state of the multibody, so :func:`bare_period` on the twin does the
    same PyBullet work as on ``original``, whose own simulation is left untouched.
    """
    states = p.getJointStates(original._robot, original._joints, original._cid)
    twin._c.resetJointStatesMultiDof(
        twin._robot, twin._joints, [[s[0]] for s in states], targetVelocities=[[s[1]] for s in states]
    )
    twin._state = original._state
