"""The package's public names."""

import bipedknee


def test_all_is_sorted_and_complete():
    assert bipedknee.__all__ == sorted(bipedknee.__all__)
    missing = [name for name in bipedknee.__all__ if not hasattr(bipedknee, name)]
    assert missing == []


def test_exceptions_share_the_base_class():
    for name in bipedknee.__all__:
        obj = getattr(bipedknee, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            assert issubclass(obj, bipedknee.BipedKneeError), name
