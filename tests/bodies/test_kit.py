"""Kits as data: the bundled TOMLs read into pieces at their documented places, the velocity map's
formula and inverse, and the left-handed mirror (pieces reflected, the player's own settings kept,
every note still playable)."""

import numpy as np
import pytest
import tomllib

from warp_percussion.bodies.kit import KIT_DIR, load_kit
from warp_percussion.core.errors import UserError


@pytest.mark.parametrize("name", ["rock", "timpani", "snare"])
def test_a_bundled_kit_is_its_toml(name):
    """Each piece's centre and radius are the TOML's numbers, and its velocity map is the TOML's
    ``slowest + (fastest - slowest) u**exponent`` (documented defaults where a piece gives none)."""
    data = tomllib.loads((KIT_DIR / f"{name}.toml").read_text())["pieces"]
    kit = load_kit(name)
    assert kit.piece_names == tuple(data)
    for piece in kit.pieces:
        spec = data[piece.name]
        assert np.allclose(piece.drum.center, spec["center"]) and piece.drum.radius == pytest.approx(spec["diameter"] / 2)
        speed = {"slowest": 0.7, "fastest": 8.0, "exponent": 1.3, **spec.get("speed", {})}
        u = (np.array([1, 64, 127]) - 1) / 126.0
        expected = speed["slowest"] + (speed["fastest"] - speed["slowest"]) * u ** speed["exponent"]
        assert np.allclose(piece.speeds.speed([1, 64, 127]), expected)
        assert np.allclose(piece.speeds.velocity(expected), [1, 64, 127])


def test_the_left_handed_kit_mirrors_the_pieces_and_keeps_the_player():
    """Mirrored: every piece's centre and normal reflected through x-z, the pedals moved with them,
    a drummer setting given to the kit kept, the kick still the beater's and every piece in reach
    of a limb allowed to play it."""
    right, left = load_kit("rock", foot_ks=70.0), load_kit("rock", left_handed=True, foot_ks=70.0)
    flip = np.array([1.0, -1.0, 1.0])
    for a, b in zip(right.pieces, left.pieces):
        assert np.allclose(b.drum.center, a.drum.center * flip) and np.allclose(b.drum.normal, a.drum.normal * flip)
    assert np.allclose(left.character.joint_values("ks")[-2:], right.character.joint_values("ks")[-2:])
    assert left.character.joint_values("ks")[-1] == pytest.approx(70.0)
    for key in ("right_pedal", "left_pedal"):
        assert np.allclose(left.character.params[key], np.asarray(right.character.params[key]) * flip)
    pieces = np.arange(left.piece_count)
    arts = np.array(["kick" if p.kind == "kick" else "pedal" if p.kind == "stop" else "head" for p in left.pieces])
    reach = left.reachable(pieces, left.strike_points(pieces, arts))
    assert reach.any(axis=1).all(), dict(zip(left.piece_names, reach.tolist()))
    assert reach[left.index("kick")].tolist() == [False, False, True, False]


def test_a_bad_kit_file_names_the_file_and_key(tmp_path):
    """An unknown piece key, a bad kind or a reversed speed map: a UserError naming file and key."""
    base = (KIT_DIR / "snare.toml").read_text()
    for old, new, key in (("[pieces.snare]\n", "[pieces.snare]\ntilt_axis = 1.0\n", "tilt_axis"),
                          ('kind = "drum"', 'kind = "gong"', "kind"),
                          ("[pieces.snare]\n", "[pieces.snare]\nspeed = { slowest = 5.0, fastest = 1.0 }\n", "speed")):
        path = tmp_path / "kit.toml"
        path.write_text(base.replace(old, new))
        with pytest.raises(UserError, match=key) as info:
            load_kit(str(path))
        assert str(path) in str(info.value)
