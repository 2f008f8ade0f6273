"""Training and live classification of spectra (Qt-free).

Contract used by the UI: :mod:`.dataset` (``Dataset``, ``load_dataset``, ``load_slurp``),
:mod:`.training` (``TrainingConfig``, ``train``, ``TrainingCancelled``), :mod:`.results`
(``TrainingResult``, ``ResultRow``), :mod:`.trained` (``TrainedModel``), :mod:`.model_file`
(``save_model``, ``load_model``, ``ModelFileError``), :mod:`.live` (``LiveClassifier``),
:mod:`.bayes` (``BayesFilter``), :mod:`.evaluation` (``evaluate``, ``sequence_accuracy``),
:mod:`.chain` (``ChainConfig``).
"""

from spectrogui.core.model.bayes import BayesFilter
from spectrogui.core.model.chain import ChainConfig
from spectrogui.core.model.dataset import Dataset, DatasetError, load_dataset, load_slurp
from spectrogui.core.model.evaluation import EvaluationResult, evaluate, sequence_accuracy
from spectrogui.core.model.live_classifier import LiveClassifier
from spectrogui.core.model.model_file import ModelFileError, load_model, save_model
from spectrogui.core.model.results import ResultRow, TrainingResult
from spectrogui.core.model.trained import TrainedModel
from spectrogui.core.model.training import TrainingCancelled, TrainingConfig, TrainingError, train

__all__ = [
    "BayesFilter",
    "ChainConfig",
    "Dataset",
    "DatasetError",
    "load_dataset",
    "load_slurp",
    "EvaluationResult",
    "evaluate",
    "sequence_accuracy",
    "LiveClassifier",
    "ModelFileError",
    "load_model",
    "save_model",
    "ResultRow",
    "TrainingResult",
    "TrainedModel",
    "TrainingCancelled",
    "TrainingConfig",
    "TrainingError",
    "train",
]
