#pragma once
/// \file document.h
/// A small document model (headings, paragraphs, tables, figures of line plots, code) and its two
/// renderings: a self-contained HTML page with every figure as inline SVG, and a PDF (A4, the
/// PDF base fonts, vector figures). Both draw each plot with the same code (one Canvas
/// interface), so the HTML and the PDF show the same axes, ticks and curves. Deterministic: the
/// output depends on the document only (numbers are formatted with std::to_chars, no locale).
/// What the thesis report (report.h) is written in; no Qt.
#include <string>
#include <vector>

namespace quadtrack::doc {

/// One curve. Time plots and x-y plots use x and y; an isometric (3D) plot uses x, y and z.
struct Series {
  std::string label;
  std::vector<double> x, y, z;
  int colour = 0;       ///< index into the palette (0 blue, 1 red, 2 green, 3 purple, 4 orange)
  bool dashed = false;  ///< references are drawn dashed
};

enum class PlotKind {
  kLines,      ///< y over x with axes, ticks and a grid
  kIsometric,  ///< (x, y, z) in an isometric projection of its bounding box (3D figures)
};

struct Plot {
  PlotKind kind = PlotKind::kLines;
  std::string title;
  std::string x_label, y_label, z_label;
  std::vector<Series> series;
  bool equal_axes = false;  ///< kLines: one scale for x and y (a top view)
};

/// One numbered figure: one or more panels side by side and a caption.
struct Figure {
  std::string caption;
  std::vector<Plot> panels;
};

struct Table {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  /// A cell whose whole text is PASS or FAIL is coloured; numbers are right-aligned.
};

struct Block {
  enum class Kind { kHeading, kParagraph, kList, kTable, kFigure, kCode };
  Kind kind = Kind::kParagraph;
  int level = 1;  ///< heading level 1..3
  std::string text;
  std::vector<std::string> items;  ///< kList
  Table table;
  Figure figure;
  std::string summary;  ///< kCode: the folded block's title (HTML <details>)
};

/// The document: a title and its blocks in reading order.
class Document {
 public:
  std::string title;
  std::string subtitle;
  std::vector<Block> blocks;

  void heading(int level, std::string text);
  void paragraph(std::string text);
  void list(std::vector<std::string> items);
  void table(Table t);
  void figure(Figure f);
  /// A block of verbatim text (a scenario's JSON), folded under `summary` in the HTML.
  void code(std::string summary, std::string text);
};

/// The page as HTML5: one file, CSS and SVG inline, a table of contents of the level-2 headings.
std::string toHtml(const Document& d);
/// The document as PDF 1.4: A4 pages, Helvetica/Courier (the base fonts, WinAnsi; Greek letters
/// and symbols outside it are spelt out), figures as vector paths, page numbers.
std::string toPdf(const Document& d);
/// One plot as a standalone SVG element of w x h px.
std::string plotToSvg(const Plot& p, double w, double h);

/// A number with `digits` significant digits, shortest form ("0.5", "1.2e-05", "-3").
std::string formatNumber(double v, int digits = 4);
/// Tick positions for [lo, hi]: multiples of 1, 2 or 5 times a power of ten, about `target` of
/// them, all inside [lo, hi].
std::vector<double> niceTicks(double lo, double hi, int target = 5);
/// At most about 2 * columns points that keep each column's minimum and maximum (the shape a
/// plot of that width can show), in time order; the first and last points are kept.
std::vector<std::size_t> decimateMinMax(const std::vector<double>& x, const std::vector<double>& y,
                                        std::size_t columns);

}  // namespace quadtrack::doc
