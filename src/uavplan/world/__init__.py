"""The world a path is planned in: terrain (DEMs), georeferencing, the obstacle kinds, and their readers."""
