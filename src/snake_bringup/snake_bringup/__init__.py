"""Bring-up of the snake graph: start, watch and stop its processes; configs, launch files, model."""
