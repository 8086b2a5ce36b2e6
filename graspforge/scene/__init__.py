"""Cluttered scenes (paper §IV-B): objects dropped onto a table and settled in MuJoCo, cameras on a
spherical shell, RGB-D rendering and point clouds. Stage-agnostic: ``scene-build`` and ``render``
call these modules, as will collide, label and evaluate.

World frame: metres, z up, origin at the centre of the table's top surface. Quaternions are
(w, x, y, z). Segmentation labels: ``BACKGROUND`` (no surface), ``TABLE``, and ``FIRST_OBJECT + i``
for the i-th object kept in a scene.
"""

BACKGROUND = 0
TABLE = 1
FIRST_OBJECT = 2
