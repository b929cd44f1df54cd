"""Datasets over synth output: sequences, undistortion, 3-frame snippets, augmentation."""
