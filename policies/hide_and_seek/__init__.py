"""Players of hide-and-seek that only that game serves: scripted teams, plank handling, the emergence (self-play) recipe, its tabular encoder."""
