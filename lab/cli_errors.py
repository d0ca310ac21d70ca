"""How the CLI words an engine error: a bad parameter by the flag that sets it.

The engine names a bad argument by its parameter (``lab.server.errors.ParameterError``:
"num_envs: must be >= 1, got 0"), since a browser user or a script never typed a flag; here
``lab eval --num-envs 0`` reads "--num-envs: must be >= 1, got 0". Cheap to import: nothing of
lab.server is loaded until an error needs it.
"""

from __future__ import annotations

# Engine parameters whose flag is not "--" + the name with "-" for "_" (a positional argument:
# its name as the usage line shows it).
FLAG_OF_PARAMETER = {"worlds": "--world", "overrides": "--set", "experiment": "EXPERIMENT"}


def flag_of(parameter: str) -> str:
    """The flag that sets engine parameter ``parameter`` (``num_envs`` -> ``--num-envs``)."""
    return FLAG_OF_PARAMETER.get(parameter, "--" + parameter.replace("_", "-"))


def user_message(err: Exception) -> str:
    """The error as a CLI user reads it: a bad engine parameter (and any it mentions) named by
    its flag."""
    from lab.server.errors import ParameterError  # loaded already: the engine raised ``err``

    return err.worded(flag_of) if isinstance(err, ParameterError) else str(err)
