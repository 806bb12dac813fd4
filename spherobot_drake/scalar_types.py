"""The scalar types every templated block is defined for (``TemplateSystem.define``)."""

from pydrake.autodiffutils import AutoDiffXd

__all__ = ["SCALAR_TYPES"]

#: float and AutoDiffXd (for ``Linearize``). Symbolic ``Expression`` is left out because the
#: blocks branch on values (saturation, unwrapping).
SCALAR_TYPES = [float, AutoDiffXd]
