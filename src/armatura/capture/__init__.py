"""Motion capture onto characters: retargeting across skeletons, contacts kept planted, and
the anonymous body (see ``docs/capture.md``)."""

from armatura.capture.anonymous import NEUTRAL_HEIGHT, PROPORTIONS, neutral_body
from armatura.capture.contacts import contact_intervals, find_contacts
from armatura.capture.gait_features import GaitFeatures, foot_strikes, gait_features, kept
from armatura.capture.metrics import character_height, normalized_mse, round_trip_error
from armatura.capture.plant import pin_goals, plant
from armatura.capture.retarget import CHAINS, RetargetMap, leg_length, retarget, retarget_map
from armatura.capture.transfer import Transfer, naive_retarget, source_contacts, transfer

__all__ = [
    "CHAINS", "NEUTRAL_HEIGHT", "PROPORTIONS", "GaitFeatures", "RetargetMap", "Transfer",
    "character_height", "contact_intervals", "find_contacts", "foot_strikes", "gait_features",
    "kept", "leg_length", "naive_retarget", "neutral_body", "normalized_mse", "pin_goals",
    "plant", "retarget", "retarget_map", "round_trip_error", "source_contacts", "transfer",
]  # fmt: skip
