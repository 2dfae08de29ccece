"""The output layer: the figures' view model, matplotlib figures, the HTML report, the shared
HTML/text escaping and the progress display."""
