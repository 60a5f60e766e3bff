import json, numpy as np
from scipy.stats import binomtest, wilcoxon
EDGE = {0,1,2,15,16,17}
def load(f): return {r['seed']: r for r in map(json.loads, open(f'results/{f}/scenes.jsonl'))}
out = {}
for label, seeds in [("seeds 0+1", ["parametric", "s1"]), ("seed 8", ["s8"]), ("seeds 0+1+8", ["parametric", "s1", "s8"])]:
    A, B = {}, {}
    for n in seeds:
        A.update(load(f'planning-200-{n}-final-look-v10')); B.update(load(f'planning-200-{n}-final-look-v11'))
    keys = sorted(A)
    sa = np.array([A[k]['success'] for k in keys]); sb = np.array([B[k]['success'] for k in keys])
    won = int(np.sum(sb & ~sa)); lost = int(np.sum(sa & ~sb))
    def k5(R): return np.array([R[k]['final_look_k5_error_mm'] if R[k].get('final_look_k5_error_mm') is not None else np.nan for k in keys])
    ea, eb = k5(A), k5(B)
    ok = np.isfinite(ea) & np.isfinite(eb)
    edge = np.array([A[k]['target_port'] in EDGE for k in keys])
    row = {"scenes": len(keys), "successes_before": int(sa.sum()), "successes_after": int(sb.sum()),
           "won": won, "lost": lost, "mcnemar_p": float(binomtest(won, won+lost, 0.5).pvalue),
           "edge_before": int(sa[edge].sum()), "edge_after": int(sb[edge].sum()), "edge_scenes": int(edge.sum()),
           "middle_before": int(sa[~edge].sum()), "middle_after": int(sb[~edge].sum()),
           "k5_before_median_p95": [round(float(np.median(ea[ok])),3), round(float(np.percentile(ea[ok],95)),3)],
           "k5_after_median_p95": [round(float(np.median(eb[ok])),3), round(float(np.percentile(eb[ok],95)),3)],
           "k5_better": int(np.sum(eb[ok] < ea[ok])), "k5_worse": int(np.sum(eb[ok] > ea[ok])),
           "k5_wilcoxon_p": float(wilcoxon(ea[ok], eb[ok]).pvalue),
           "edge_k5_after_median_p95": [round(float(np.median(eb[ok & edge])),3), round(float(np.percentile(eb[ok & edge],95)),3)],
           "edge_k5_before_median_p95": [round(float(np.median(ea[ok & edge])),3), round(float(np.percentile(ea[ok & edge],95)),3)],
           "middle_k5_after_median_p95": [round(float(np.median(eb[ok & ~edge])),3), round(float(np.percentile(eb[ok & ~edge],95)),3)],
           "k5_within_1mm_before_after": [int(np.sum(ea[ok] < 1)), int(np.sum(eb[ok] < 1))],
           "failures_after": {r: sum(1 for k in keys if B[k]['reason']==r) for r in set(B[k]['reason'] for k in keys) if r!='success'},
           "final_look_s_median_after": round(float(np.median([B[k]['final_look_s'] for k in keys if B[k].get('final_look_s') is not None])),3),
           "found": int(ok.sum())}
    out[label] = row
    print(label, json.dumps(row))
json.dump(out, open('results/planning-compare-v11/pooled.json', 'w'), indent=1)
