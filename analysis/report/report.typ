// The fleetcert design-margin report. Every number comes formatted from Python in the data
// file named by sys.inputs.data (see analysis/report/document.py); nothing is computed here.
#let data = json(sys.inputs.data)
#let meta = data.meta
#let cert = data.certificate

#set document(
  title: "Design-margin report: " + meta.mission,
  author: "fleetcert " + meta.tool_version,
  date: datetime(year: meta.date.year, month: meta.date.month, day: meta.date.day),
)
#set page(
  paper: "a4",
  margin: (x: 1.8cm, top: 2cm, bottom: 2cm),
  header: context {
    if counter(page).get().first() > 1 [
      #set text(8pt, fill: luma(90))
      #meta.mission #h(1fr) report #meta.report_id #h(1fr) #meta.date.iso
    ]
  },
  footer: context [
    #set text(8pt, fill: luma(90))
    fleetcert #meta.tool_version #h(1fr) page #counter(page).display() of #counter(page).final().first()
  ],
)
#set text(font: "Libertinus Serif", size: 10pt, lang: "en")
#set par(justify: false)
#set heading(numbering: "1.1")
#show heading.where(level: 1): it => { pagebreak(weak: true); it; v(0.3em) }
#show raw: set text(font: "DejaVu Sans Mono", size: 8pt)

#let status-colour(s) = if s == "PASS" { rgb("#1a7f37") } else if s == "FAIL" { rgb("#c62828") } else { rgb("#b26a00") }
#let status(s) = text(fill: status-colour(s), weight: "bold", s)
#let verdict-colour(v) = if v == "PASS" { rgb("#1a7f37") } else if v == "FAIL" { rgb("#c62828") } else { rgb("#b26a00") }
// a condition id, breakable after its underscores and brackets
#let cid(s) = raw(s.replace("_", "_\u{200b}").replace("[", "\u{200b}["))
#let m(s) = if s == "" { [] } else { eval(s, mode: "math") }

#let figure-list(figs) = for f in figs {
  figure(image(f.file, width: f.at("width", default: 1.0) * 100%), caption: f.caption)
}

// ---------------------------------------------------------------------------- front page
#align(center)[
  #v(1cm)
  #text(11pt, fill: luma(80))[DESIGN-MARGIN REPORT · TIME-CRITICAL COOPERATIVE PATH FOLLOWING]
  #v(0.4cm)
  #text(24pt, weight: "bold", meta.mission)
  #v(0.1cm)
  #text(11pt, meta.description)
  #v(0.8cm)
  #block(
    width: 100%,
    inset: 14pt,
    radius: 4pt,
    stroke: 2pt + verdict-colour(cert.verdict),
    text(40pt, weight: "bold", fill: verdict-colour(cert.verdict), cert.verdict_word),
  )
  #text(9pt)[certificate verdict #raw(cert.verdict) over #cert.hypotheses hypothesis rows (#cert.conditions conditions in all)#if cert.certifying_route != none and cert.certifying_route != "both" [, certified by the #cert.certifying_route route]]
  #let by(c) = if c.certifying_route != none and c.certifying_route != "both" [ by the #c.certifying_route route] else []
  #if data.paper != none [
    #v(0.1cm)
    #text(10pt)[*on paper* (the declared autopilot bounds): #text(weight: "bold", fill: verdict-colour(data.paper.verdict), data.paper.verdict_word)#by(data.paper)]\
    #text(10pt)[*with measured bounds* (those of the flight, as `certify --measured`): #text(weight: "bold", fill: verdict-colour(cert.verdict), cert.verdict_word)#by(cert)]
  ]
  #if cert.routes.len() > 1 [
    #v(0.1cm)
    #text(9pt)[#cert.routes.map(r => [#r.route route: #text(weight: "bold", fill: verdict-colour(r.verdict), r.word) (#r.not_met of #r.hypotheses hypothesis rows not met)]).join(h(1.2em))]
  ]
  #if data.dispersed != none [
    #v(0.1cm)
    #let d = data.dispersed
    #text(10pt, fill: if d.inside == d.count { rgb("#1a7f37") } else { rgb("#c62828") })[*#d.inside of #d.count dispersed configurations* (#raw("--seed") #d.seed) stayed inside every certified envelope of the #d.route route#if d.inside < d.count [: a hypothesis failed or the certificate is wrong for the others]]
  ]
]
#v(0.4cm)
#grid(
  columns: (auto, 1fr),
  column-gutter: 12pt,
  row-gutter: 6pt,
  [*Mission file*], raw(meta.mission_file),
  [*Fleet*], [#meta.fleet],
  [*Report date*], [#meta.date.iso],
  [*Report ID*], raw(meta.report_id),
  [*Evidence*], [#meta.evidence],
  [*Smallest margin*], if cert.smallest == none [none finite] else [
    #cert.smallest.margin at #cid(cert.smallest.id) #cert.smallest.equation (#cert.smallest.group)
  ],
)
#v(0.3cm)
#let not-met(title, rows) = if rows.len() > 0 {
  block(text(weight: "bold", title))
  table(
    columns: (34%, auto, auto, 1fr),
    stroke: 0.4pt + luma(160),
    inset: 3pt,
    table.header([*condition*], [*route*], [*equation*], [*reason*]),
    ..rows.map(r => (text(8pt, cid(r.id)), text(8pt, r.route), text(8pt, r.equation), text(8pt, r.reason + if r.role != "hypothesis" [ (#r.role)] else []))).flatten(),
  )
}
#not-met("Failing conditions", cert.failed)
#not-met("Unknown conditions", cert.unknown)
#if cert.failed.len() == 0 and cert.unknown.len() == 0 [Every condition #if cert.certifying_route != none and cert.certifying_route != "both" [of the #cert.certifying_route route ]passes.]
#if cert.other_routes.len() > 0 { not-met("Not met on the other route (not needed: the " + cert.certifying_route + " route certifies)", cert.other_routes) }
#if data.dispersed != none and data.dispersed.left.len() > 0 {
  block(text(weight: "bold", fill: rgb("#c62828"), "Dispersed configurations outside a certified envelope"))
  table(
    columns: (auto, 1fr),
    stroke: 0.4pt + luma(160),
    inset: 3pt,
    table.header([*configuration*], [*bound left*]),
    ..data.dispersed.left.map(r => (text(8pt, str(r.index)), text(8pt, r.why))).flatten(),
  )
  if data.dispersed.more > 0 [and #data.dispersed.more more (see the dispersion section)]
}
#v(1fr)
#text(8pt, fill: luma(80))[Equation numbers refer to E. Xargay, _Time-Critical Cooperative Path-Following Control of Multiple UAVs_ (PhD thesis). Margins are ratios: above 1 when a condition holds with room to spare, 1 on the boundary, below 1 when it fails. Only hypothesis rows decide the verdict; advisory rows are shown for information.]

// ---------------------------------------------------------------------------- certificate
= The certificate
Every condition of the certificate (#raw("fleetcert certify" + meta.certify_flags + " --json")), grouped by lemma or theorem. The value is compared with the threshold by the relation shown; the margin is the ratio described on the front page.

#for g in cert.groups [
  == #g.title
  #table(
    columns: (26%, 1fr, auto, auto, auto, auto, auto, auto),
    stroke: 0.4pt + luma(170),
    inset: (x: 3pt, y: 3.5pt),
    align: (left, left, left, right, center, right, right, left),
    table.header([*condition*], [*equation*], [*ref.*], [*value*], [], [*threshold*], [*margin*], [*status*]),
    ..g.rows.map(r => (
      [#cid(r.id)#if r.role != "hypothesis" [ #text(7pt, fill: luma(90))[(#r.role)]]#if r.route != "both" [ #text(7pt, fill: luma(90))[#r.route]]],
      [#text(8.5pt, m(r.math))#if r.math == "" [#text(8.5pt, r.description)]],
      text(8.5pt, r.equation),
      text(9pt, r.value),
      r.relation,
      text(9pt, r.threshold),
      text(9pt, r.margin),
      status(r.status),
    )).flatten(),
  )
  #let noted = g.rows.filter(r => r.remark != "")
  #if noted.len() > 0 [
    #set text(8pt)
    #for r in noted [- #cid(r.id): #r.remark]
  ]
]
#if cert.notes.len() > 0 [
  == Notes
  #set text(9pt)
  #for n in cert.notes [- #n]
]

== Certified quantities
// the table may break (its header repeats); a heading keeps to what follows it
#block(table(
  columns: (1fr, auto, auto, auto),
  stroke: 0.4pt + luma(170),
  inset: 4pt,
  align: (left, right, left, left),
  table.header([*quantity*], [*value*], [*unit*], [*ref.*]),
  ..data.quantities.map(g => (
    table.cell(colspan: 4, fill: luma(238), text(9pt, weight: "bold", g.section)),
    ..g.rows.map(q => (q.label, q.value, q.unit, q.equation)).flatten(),
  )).flatten(),
))

// ---------------------------------------------------------------------------- figure sections
#for s in data.sections [
  = #s.title
  #s.text
  #for t in s.tables {
    set text(8.5pt)
    table(
      columns: t.header.len(),
      stroke: 0.4pt + luma(170),
      inset: 3.5pt,
      align: (x, y) => if x == 0 or y == 0 { left } else { right },
      table.header(..t.header.map(h => [*#h*])),
      ..t.rows.flatten().map(c => if c in ("PASS", "FAIL", "UNKNOWN") { status(c) } else { c }),
    )
  }
  #figure-list(s.figures)
]

// ---------------------------------------------------------------------------- traceability
= Traceability
#let tr = data.traceability
#table(
  columns: (auto, 1fr),
  stroke: 0.4pt + luma(170),
  inset: 4pt,
  ..tr.rows.map(r => (r.at(0), text(8.5pt, r.at(1)))).flatten(),
)
== Input files (sha256)
#table(
  columns: (auto, 1fr),
  stroke: 0.4pt + luma(170),
  inset: 4pt,
  table.header([*file*], [*sha256*]),
  ..tr.files.map(f => (text(8.5pt, f.at(0)), raw(f.at(1)))).flatten(),
)
== Regenerate
#raw(tr.command, block: true)
