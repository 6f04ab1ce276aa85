// MathJax set-up for pymdownx.arithmatex (generic mode), as in mkdocs-material's documentation;
// MathJax itself is vendored (javascripts/mathjax/tex-svg-full.js), so the site renders offline.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
    // the vendored build renders offline; enrichment and the explorer would fetch speech data
    enableEnrichment: false,
    enableExplorer: false,
    menuOptions: { settings: { explorer: false } }
  }
};

document$.subscribe(() => {
  MathJax.startup.output.clearCache()
  MathJax.typesetClear()
  MathJax.texReset()
  MathJax.typesetPromise()
})
