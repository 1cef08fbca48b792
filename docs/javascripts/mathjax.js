// MathJax 3 configuration; the component itself (assets/mathjax/tex-chtml.js) is served by the
// site (docs/hooks/offline.py copies it from the django-static-mathjax package), never a CDN.
// Inside the page body (.md-typeset) math is typeset only in pymdownx.arithmatex spans (Markdown
// pages) and in the rendered Markdown/LaTeX cells of the tutorial notebooks, with everything
// nested in them, so a "$" in code, outputs or docstrings is left alone. (Material's usual
// ignoreHtmlClass ".*|" would also skip the <p> inside a notebook's Markdown cell.)
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"], ["$", "$"]],
    displayMath: [["\\[", "\\]"], ["$$", "$$"]],
    processEscapes: true,
    processEnvironments: true,
    tags: "ams",
  },
  options: {
    ignoreHtmlClass: "md-typeset",
    processHtmlClass: "arithmatex|jp-RenderedMarkdown|jp-RenderedLatex",
  },
};
