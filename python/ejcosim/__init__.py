"""ejcosim — FMI 2.0 co-simulation of an elastic-joint 6-DOF industrial robot (TV800) and its controller."""

__version__ = "0.1.0"
