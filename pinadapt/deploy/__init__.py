"""The controller a user runs on a robot: one object, built by the design or loaded from a file.

:class:`~pinadapt.deploy.controller.ArmController` turns the measured joint
state into the torque to send, with the reference, the blended start, the
conditioning, the learned feedforward, the command filter, the model of the
drive, the velocity filter and the adaptation inside. ``pinadapt run``,
``rates``, ``sweep``, ``compare`` and the real-time loop all run it; so does
your own loop. :mod:`pinadapt.deploy.files` saves it to a TOML file (arrays in
an ``.npz`` beside it) and loads it back without any model library: this
package imports neither Pinocchio, nor example-robot-data, nor MuJoCo (an
import contract checks it).
"""

from pinadapt.deploy.controller import ArmController, load_controller
from pinadapt.deploy.files import save_controller

__all__ = ["ArmController", "load_controller", "save_controller"]
