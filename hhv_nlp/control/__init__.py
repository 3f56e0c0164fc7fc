"""Controllers: shift schedules and power-management rules."""
