"""Thesis analyses on top of the physics: manoeuvres (linear and nonlinear), similitude between
full and 1/14 scale, and the figures of ``docs/figures.md`` (matplotlib, imported lazily)."""
