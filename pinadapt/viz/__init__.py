"""Outputs a person looks at: matplotlib figures and meshcat scenes, live views and standalone recordings."""
