"""learn: self-supervised depth and pose learning (Endo-SfMLearner) on synth output."""

__version__ = "0.2.0"
