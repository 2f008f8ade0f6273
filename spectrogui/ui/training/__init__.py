"""The training tab: pick data, train and compare classifiers (the paper's Table I, the
accuracy-vs-components curves, the confusion matrix), save, load, and use a model live.
The work is done by :mod:`spectrogui.core.model` on background threads."""

from __future__ import annotations

from spectrogui.ui.training.training_tab import MessageBar, TrainingTab

__all__ = ["TrainingTab", "MessageBar"]
