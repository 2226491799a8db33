"""Body proportions as fractions of the stature H, and the rules' geometry in those units.

Segment lengths after Drillis & Contini (1966) as tabulated by Winter, *Biomechanics and Motor Control
of Human Movement* (table 4.1). The stature is estimated per frame from the head-to-foot path of the
skeleton, so nothing depends on the capture's units.
"""

UPPER_ARM = 0.186
FOREARM = 0.146
HAND = 0.108
THIGH = 0.245
SHANK = 0.246
FOOT_LENGTH = 0.152
ANKLE_HEIGHT = 0.039
#: Shoulder-joint centres to hip-joint centres: acromion height 0.818 H, the gleno-humeral centre about
#: 0.03 H below it, hip joints at the greater trochanters' height 0.53 H.
TRUNK = 0.26
#: Each hip-joint centre lies 36 % of the inter-ASIS width (0.143 H) from the pelvis's midline (Bell,
#: Pedersen & Brand 1990).
HIP_HALF_SEPARATION = 0.05
#: Hull points farther than this (fraction of stature) from a hand's or foot's skeleton are not its own.
OWNER_REACH = 0.15
#: The least radius of a shank or foot: the minimal ankle girth, about 0.12 H (21 cm at 1.75 m), over 2 pi.
ANKLE_RADIUS = 0.02
HEAD_RADIUS = 0.06  # about half the head's breadth (0.11 H) or length
