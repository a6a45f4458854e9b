"""Validates USD files with Pixar's own validators (PyPI usd-core, `pxr.UsdValidation`).

    python tools/usdcheck.py FILE.usda [FILE ...]

Opens each file as a stage and runs every registered validator over it, with every variant of
every variant set selected in turn (the levels of detail). Prints each error and exits 1 if any
file has one, 0 otherwise. usd-core ships no `usdchecker` binary; this is its stand-in.
"""

import sys

from pxr import Usd, UsdValidation


def variant_selections(stage):
    """Every (prim path, variant set, variant) on the stage."""
    out = []
    for prim in stage.Traverse():
        sets = prim.GetVariantSets()
        for name in sets.GetNames():
            for variant in sets.GetVariantSet(name).GetVariantNames():
                out.append((prim.GetPath(), name, variant))
    return out


def validate_stage(stage):
    """The validation errors on `stage` as it is composed now, as strings."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    context = UsdValidation.ValidationContext(validators)
    errors = context.Validate(stage)
    return [f"{e.GetType()}: {e.GetName()}: {e.GetMessage()}" for e in errors]


def validate(path):
    """All validation errors of the file at `path`, under every variant selection."""
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        return [f"{path}: USD cannot open it"]
    errors = [f"{path}: {e}" for e in validate_stage(stage)]
    for prim_path, set_name, variant in variant_selections(stage):
        prim = stage.GetPrimAtPath(prim_path)
        vset = prim.GetVariantSets().GetVariantSet(set_name)
        before = vset.GetVariantSelection()
        vset.SetVariantSelection(variant)
        errors += [f"{path} ({set_name}={variant}): {e}" for e in validate_stage(stage)]
        vset.SetVariantSelection(before)
    return errors


def main(paths):
    failed = False
    for path in paths:
        errors = validate(path)
        for e in errors:
            print(e)
        print(f"{path}: {'ok' if not errors else f'{len(errors)} error(s)'}")
        failed |= bool(errors)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
