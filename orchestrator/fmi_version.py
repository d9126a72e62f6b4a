"""What the master and the run's checks need to know of an FMU's FMI version (2.0 or 3.0).

fmpy reads both; the rest of comanip speaks FMI 2.0's value types.  ``read_description``
reads a model description and, for an FMI 3.0 FMU, names each variable's type by its FMI 2.0
kind (Float64 -> Real, Int32 -> Integer; Boolean and String keep theirs), the kinds the
connection rules, the parameter checks and the master's arrays are keyed by.  The FMI 3.0
calls behind each kind are in ``FMI3_CALLS``.
"""

__all__ = ["read_description", "fmi_major", "FMI3_KINDS", "FMI3_CALLS"]

FMI3_KINDS = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}
FMI3_CALLS = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def fmi_major(md):
    """2 or 3: the major FMI version of an fmpy ModelDescription."""
    return 3 if str(md.fmiVersion).startswith("3") else 2


def read_description(path, validate=True):
    """fmpy's ModelDescription of the FMU at ``path``, FMI 3.0 types named by their FMI 2.0 kinds (above).

    An FMI 3.0 variable of a type comanip does not connect (Float32, Int8, Binary, Clock, ...) keeps
    its name: the connection rules refuse it as for any unsupported type.
    """
    from fmpy import read_model_description

    md = read_model_description(str(path), validate=validate)
    if fmi_major(md) == 3:
        for v in md.modelVariables:
            v.type = FMI3_KINDS.get(v.type, v.type)
    return md
