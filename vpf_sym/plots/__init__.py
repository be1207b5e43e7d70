"""Matplotlib figures (Agg, no pyplot state): paths, comparisons, steering fields."""

from vpf_sym.plots.figures import comparison_figure, field_figure, path_figure, save_figure

__all__ = ["comparison_figure", "field_figure", "path_figure", "save_figure"]
