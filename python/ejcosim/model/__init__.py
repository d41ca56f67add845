"""The TV800 robot model, written once: geometry, parameters, symbolic dynamics, code generation."""
