"""Human-robot collaboration: robot controllers, two-agent training and terminal play."""
