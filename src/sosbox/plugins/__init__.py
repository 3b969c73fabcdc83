"""Plugin hooks (pluggy, entry-point group ``sosbox``) and the registry built from them."""

from sosbox.plugins.manager import Registry, build_plugin_manager, get_registry
from sosbox.plugins.records import CliCommand, ConstraintFamilySpec

__all__ = ["CliCommand", "ConstraintFamilySpec", "Registry", "build_plugin_manager", "get_registry"]
