"""Reports: window metrics, plots, and the HTML/Markdown pages."""
