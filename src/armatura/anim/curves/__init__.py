"""Curve families that become tracks: Blender Bezier F-curves (:mod:`.bezier`), Penner easing
as Blender evaluates it (:mod:`.easing`), Hermite / Catmull-Rom / cardinal / Kochanek-Bartels
tangents (:mod:`.tangents`) and the C1 quaternion spline (:mod:`.rotation_spline`)."""
