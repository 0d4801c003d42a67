"""Physics: ragdolls (pure data specs, MuJoCo behind one adapter) and spring bones (pure numpy)."""
