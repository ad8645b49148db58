"""Proportions (metres) and colours of the default avatar, shared by its face and body
builders. The face looks along +z with x to its left and y up, origin at the head centre."""

from __future__ import annotations

import numpy as np

# Proportions (metres)
AX, AY, AZ = 0.072, 0.105, 0.090  # head semi-axes
Y_EYE, X_EYE = 0.016, 0.032  # pupil height and half eye separation
EYE_HALF_WIDTH = 0.0148  # pupil to eye corner
IRIS_R = 0.0058  # iris radius: the neutral lids touch it
EYE_R = 0.0115  # eyeball radius
LID = 0.0012  # eyelid thickness over the eyeball
Y_MOUTH, X_MOUTH = -0.047, 0.025  # mouth line and inner lip corner
NOSE_BOTTOM, NOSE_TIP = -0.027, -0.016
SPINE_TOP = np.array([0.0, -0.042, -0.012])  # feature point 7.1, head rotation centre
JAW_PIVOT = np.array([0.0, -0.004, -0.012])

SKIN = (0.93, 0.75, 0.63)
LIPS = (0.74, 0.36, 0.37)
BROW = (0.28, 0.18, 0.12)
HAIR = (0.30, 0.18, 0.10)
SCLERA = (0.96, 0.95, 0.93)
IRIS = (0.28, 0.45, 0.62)
PUPIL = (0.02, 0.02, 0.03)
TEETH = (0.95, 0.93, 0.86)
TONGUE = (0.80, 0.42, 0.45)
MOUTH = (0.20, 0.05, 0.06)
SHIRT = (0.22, 0.38, 0.62)
TROUSERS = (0.20, 0.21, 0.26)
SHOES = (0.12, 0.10, 0.09)
