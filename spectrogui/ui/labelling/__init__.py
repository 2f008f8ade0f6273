"""The labelling panel: pick the class of the object in the fingers, edit the taxonomy."""

from spectrogui.ui.labelling.class_picker import ClassPicker
from spectrogui.ui.labelling.labelling_panel import LabellingPanel
from spectrogui.ui.labelling.taxonomy_editor import TaxonomyEditor

__all__ = ["ClassPicker", "LabellingPanel", "TaxonomyEditor"]
