"""The physics of the model."""
