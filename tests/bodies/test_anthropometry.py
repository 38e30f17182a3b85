"""Segment parameters of the arm against de Leva (1996), typed in from the paper.

de Leva, P. (1996). Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters. J. Biomech.
29(9), 1223–1230, Table 4 (males: stature 174.1 cm, mass 73.0 kg): segment length [mm] between
joint centres, mass [% body mass], centre of mass [% length from the proximal joint], radii of
gyration [% length] about the sagittal (antero-posterior), transverse (medio-lateral) and
longitudinal axes. The expected values are computed here from these ratios, not read back from
the package's table or its MJCF export.
"""

import numpy as np
import pytest

from warp_percussion.bodies.character import load_character

DE_LEVA_STATURE = 1.741  # [m]
# segment: length [mm], mass [%], CoM [%], r_sagittal, r_transverse, r_longitudinal [%]
TABLE_4_MALE = {
    "upper_arm": (281.7, 2.71, 57.72, 28.5, 26.9, 15.8),  # shoulder joint centre – elbow joint centre
    "forearm": (268.9, 1.62, 45.74, 27.6, 26.5, 12.1),  # elbow – wrist joint centre
    "hand": (86.2, 0.61, 79.00, 62.8, 51.3, 40.1),  # wrist joint centre – 3rd metacarpale
}
SEGMENT_BODY = {"upper_arm": "shoulder_rotation", "forearm": "forearm_rotation", "hand": "wrist_deviation"}
"""The body (named by the joint that moves it) that carries each segment's mass."""
DISTAL_JOINT = {"upper_arm": "elbow_flexion", "forearm": "wrist_flexion"}
"""The joint whose offset from the segment's proximal joint is the segment's length."""
RTOL = 1.0e-3
"""The package scales lengths by stature / 1.74 m (the table's subject: 1.741 m): 0.06 %."""


@pytest.mark.parametrize("stature, body_mass", [(1.741, 73.0), (1.60, 55.0), (1.92, 95.0)])
def test_arm_segments_are_de_levas_for_the_body(stature, body_mass):
    """Mass, centre of mass, principal inertias (sagittal = body x, transverse = y, long axis = z)
    and length of upper arm, forearm and hand are de Leva's ratios for this stature and mass."""
    character = load_character(stature=stature, body_mass=body_mass)
    joints = {j.name: j for j in character.joints}
    for segment, (length_mm, mass_pct, com_pct, *gyration_pct) in TABLE_4_MALE.items():
        length = length_mm * 1e-3 * stature / DE_LEVA_STATURE
        mass = mass_pct / 100.0 * body_mass
        body = joints[SEGMENT_BODY[segment]]
        assert body.mass == pytest.approx(mass, rel=1e-9), segment
        np.testing.assert_allclose(body.com, [0.0, 0.0, -com_pct / 100.0 * length], rtol=RTOL, err_msg=segment)
        inertia = mass * (np.array(gyration_pct) / 100.0 * length) ** 2
        np.testing.assert_allclose(body.inertia, np.diag(inertia), rtol=2 * RTOL, err_msg=segment)
        if segment in DISTAL_JOINT:
            assert np.linalg.norm(joints[DISTAL_JOINT[segment]].offset) == pytest.approx(length, rel=RTOL), segment


def test_the_arm_weighs_de_levas_share_of_the_body():
    """Upper arm, forearm and hand together are 4.94 % of the body mass (plus the massless links and the stick)."""
    character = load_character(body_mass=80.0)
    stick = character.joints[character.sticks[0].body].mass
    links = sum(j.mass for j in character.joints if j.name in ("shoulder_flexion", "shoulder_abduction",
                                                                "elbow_flexion", "wrist_flexion"))
    arm = sum(j.mass for j in character.joints) - stick - links
    assert arm == pytest.approx(0.0494 * 80.0, rel=1e-9)
    assert links == 0.0 and stick == pytest.approx(0.047)
