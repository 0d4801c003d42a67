"""Motion capture onto characters: retargeting across skeletons, contacts kept planted, and
the anonymous body (see ``docs/capture.md``)."""

from armatura.capture.retarget import CHAINS, RetargetMap, leg_length, retarget, retarget_map

__all__ = ["CHAINS", "RetargetMap", "leg_length", "retarget", "retarget_map"]
