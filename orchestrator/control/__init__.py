"""The real-time part: clock, fixed-rate loop, force maps, delay line, controllers, safety."""
