"""Reports of a trial or a campaign folder: report.html (self-contained), report.md and junit.xml.

The HTML embeds every plot as a base64 PNG and carries its own CSS: it opens offline, from a USB
stick, on the test station. Everything is computed from the records (and signals) on disk, so a
report of a resumed campaign is the same as that of one that never stopped. All three files are
built in memory first and written only when all of them could be built.

Layout: data.py reads the folder; sections.py builds the content once (every value formatted
there); markdown.py, html.py (Jinja2, templates/) and junit.py only lay it out; write.py writes.
Change what a report says in sections.py, how it looks in the renderer or the template.
"""
