"""Pieces shared by the algorithms of this package: sum tree, n-step returns, exploration, segmentation."""
