"""The output layer: the view model the figures and the report share (view), matplotlib figures
(figures), the HTML report (report), HTML and plain-text markup (markup) and the progress
display (progress)."""
