"""The machinery behind the controller configuration: :mod:`adp_tracker.settings`.

The one validation of parameters and scenario keys lives there (stdlib only, so the nodes use
it without importing the controllers); this module names it for the configuration sections.
"""

from adp_tracker.settings import (
    SPEC_KEY,
    CheckedSection,
    ConfigSection,
    FieldSpec,
    SettingValue,
    Value,
    check_fields,
    check_value,
    coerce,
    dotted_items,
    flatten,
    leaf_fields,
    rebuild,
    setting,
)

__all__ = ['SPEC_KEY', 'CheckedSection', 'ConfigSection', 'FieldSpec', 'SettingValue', 'Value',
           'check_fields', 'check_value', 'coerce', 'dotted_items', 'flatten', 'leaf_fields',
           'rebuild', 'setting']
