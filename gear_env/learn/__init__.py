"""Learning on built datasets: models shared by the agent scripts, training and evaluation."""

from gear_env.learn.metrics import classification_metrics
from gear_env.learn.models import FeatureClassifier, device
from gear_env.learn.train import load_model, load_split, prepare, save_model, train_classifier

__all__ = ["FeatureClassifier", "classification_metrics", "device", "load_model", "load_split", "prepare",
           "save_model", "train_classifier"]
