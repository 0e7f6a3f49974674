"""MAVLink signing keys for registered vehicles: by name, from places the operator configured.

A vehicle's ``signing_key_ref`` is ``key:NAME`` (the file NAME in ``GCS_SIGNING_KEY_DIR``) or
``secret:NAME`` (the environment variable ``GCS_SIGNING_KEY_<NAME>``). Nothing else: a reference
that named any server path (``file:/etc/shadow``) or any variable (``env:GCS_API_KEYS``) let whoever
holds an API key learn which files and variables exist, and read ``/dev/zero`` without end. A name
cannot leave the folder (no separators, no leading dot); the file must be a regular file (not a
link, a device or a pipe) of exactly a key's size, read with a bound; and every failure gives the
same sentence, so an answer never tells what exists.
"""

from __future__ import annotations

import os
import re

from gcs_planner.errors import InputError
from gcs_planner.link import read_signing_key
from gcs_planner.service.settings import Settings

KEY_NAME = r"[A-Za-z0-9][A-Za-z0-9_\-]{0,63}"
REF_PATTERN = rf"^(key|secret):{KEY_NAME}$"
SECRET_PREFIX = "GCS_SIGNING_KEY_"
_REF = re.compile(REF_PATTERN)


def ref_problem(ref: str) -> str | None:
    """Why ``ref`` is not a signing key reference at all (None when its form is right)."""
    if _REF.match(ref):
        return None
    return (
        "use key:NAME (a key file in GCS_SIGNING_KEY_DIR) or secret:NAME (the variable "
        f"{SECRET_PREFIX}NAME); NAME is letters, digits, '_' or '-'"
    )


def resolve_signing_key(ref: str | None, settings: Settings) -> bytes | None:
    """The 32-byte key ``ref`` names, or None for no reference.

    Raises
    ------
    InputError
        The same sentence whether the key is missing, unreadable, not a regular file or of the wrong
        size, or no key folder is configured.
    """
    if ref is None:
        return None
    why = ref_problem(ref)
    if why is not None:
        raise InputError(f"signing_key_ref: {why}")
    kind, _, name = ref.partition(":")
    key = _from_folder(name, settings) if kind == "key" else _from_secret(name)
    if key is None:
        raise InputError(
            f"signing_key_ref {ref}: no usable key of that name (a key is a regular file in GCS_SIGNING_KEY_DIR, "
            f"or a variable {SECRET_PREFIX}NAME, holding 32 raw bytes or 64 hex digits)"
        )
    return key


def _from_folder(name: str, settings: Settings) -> bytes | None:
    if not settings.signing_key_dir:
        return None
    try:
        return read_signing_key(os.path.join(settings.signing_key_dir, name), follow_symlinks=False)
    except InputError:
        return None


def _from_secret(name: str) -> bytes | None:
    value = os.environ.get(SECRET_PREFIX + name.upper().replace("-", "_"), "")
    if len(value.strip()) != 64:
        return None
    try:
        return bytes.fromhex(value.strip())
    except ValueError:
        return None
