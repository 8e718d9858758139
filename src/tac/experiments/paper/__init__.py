"""`tac experiment paper`: the paper's experiments on our system, side by side with its numbers.

    cfg = PaperConfig(case="kundur", data="data/kundur", model="models/kundur/default",
                      out="reports/paper/kundur", sections="a,f")
    run_paper(cfg)            # writes <out>/README.md, PNGs and <out>/results/<section>.json

Sections (each skippable with ``sections``; the README is rebuilt from every ``results/*.json``
present, so regenerating one section keeps the others):

a. Total Action and reduction vs no DC per scheme (no DC, fixed set, DIC, MBC, best combination)
   at the paper's faults at the base OC, then every fault at the base OC and every event.
   S of a scheme = the dataset's simulated S of the combination the scheme picks.
b. Case studies (OC, fault): E(t) of the schemes re-simulated with the batch engine, and the
   normalised TA of every combination with the chosen and the best marked.
c. Generalisation to unseen fault buses (``case.spec.generalisation_fault_buses``), simulated with
   the batch engine: Spearman of predicted vs simulated TA, DIC's regret; Fourier spectra of the
   COI-referenced speeds for trained vs unseen faults; optionally a model trained on the corridor
   faults only (the paper's test).
d. Test MAPE against the number of training OCs (``tac.learn`` learning-curve machinery).
e. Delay robustness, offline: DIC's combination switched at t_clear + tau, communication loss
   (nothing switched) and the fixed set switched at the case's t_switch.
f. Decision time of the coordinator (every combination + argmin), p50 / p99.
g. Where we differ from the paper and why, generated from the numbers above.
h. DC designs side by side (this report's plant beside other designs' reports, ``--compare``).
i. Interaction strength: the independently tuned designs ``<name>-k<k>`` (``tac design dcs
   --k``) side by side: the fixed set against no DC and where it hurts, the headroom best - fixed,
   DIC against the best, MBC and the delay rows where computed, and what the sweep shows.

Layout: ``config`` (PaperConfig, section registry), ``context`` (inputs shared by the sections),
``schemes`` and ``mbc_cache`` (each scheme's pick per event), one module per section
(``a_schemes`` ... ``i_interaction``: ``TITLE``, ``run(ctx) -> result``, ``render(result, info) ->
Markdown lines``), ``report`` (README from the stored results) and ``runner`` (run_paper).
To add a section: a module with those three names, and its key in ``config.SECTION_MODULES``.

No ROS here: datasets, the trained surrogate, the coordinator, tac.mbc and the batch engine.
"""
