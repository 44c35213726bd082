"""Test harness, design tools and event-locating co-simulation master for the approach-and-touch FMUs."""
