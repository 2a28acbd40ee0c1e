// MathJax configuration for pymdownx.arithmatex (generic mode): render \( \) and \[ \] inside
// the spans and divs arithmatex marks with class "arithmatex", and re-typeset on page change.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
    tags: "none"
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex"
  }
};
