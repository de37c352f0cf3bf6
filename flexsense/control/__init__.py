"""Sensorless torque control: the external-torque estimate closing a torque loop over the
disturbance observer, and its closed-loop simulation against a contact."""

from .closed_loop import TorqueControlResult, simulate_torque_control
from .torque import Contact, SensorlessTorqueLoop, TorqueController, step_response_figures

__all__ = ["Contact", "TorqueController", "SensorlessTorqueLoop", "step_response_figures",
           "TorqueControlResult", "simulate_torque_control"]
