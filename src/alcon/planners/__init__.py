"""Every planner behind one interface (SPEC §7), the registry and the episode stepper."""
