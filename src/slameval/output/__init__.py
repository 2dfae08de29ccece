"""The output layer: the view model the figures and the report share (view), matplotlib figures
(figures and its panels: trajectory_panel, series_panels, box_panels), the HTML report (report and
its parts: report_summary, report_kinds, report_data, report_page, report_cells; trajectory_report
for ``slameval plot``), the plain pages of bench and history (plain_page), HTML and plain-text
markup (markup) and the progress display (progress)."""
