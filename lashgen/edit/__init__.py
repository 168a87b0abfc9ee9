"""Semantic editing in the browser (``lashgen edit``) and strands export (``lashgen export``).

session.py holds the state (renderer-free); server.py serves the page and its JSON API
with the standard library; preview.py renders the Mitsuba preview in a worker process;
static/ is the page (its own HTML, JS and CSS, and a vendored three.js).
"""
