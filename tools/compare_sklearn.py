#!/usr/bin/env python3
"""Compare pih-learn (Rust) with scikit-learn on the same synthetic force signatures.

Run from anywhere with the system python3 (numpy and scikit-learn are installed into
tools/.venv on the first run; the Rust build and tests never need them):

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE python3 tools/compare_sklearn.py [--kernel iso|ard]

(unsetting the two OpenBLAS variables, where the machine sets them, lets numpy pick its fastest
kernel, for a fair timing of scikit-learn; the script prints the kernel it ran).

What it does:
1. generates 1200 force signatures (or, with --signatures CSV, reads a collection's settled ones) shaped like the collection's (fx, fy, fz in N, mx, my, mz in
   N m) from a hidden misalignment (ex, ey) in [-3, 3] mm: lateral forces and moments that are
   saturating, coupled functions of it plus sensor noise, a normal force that hardly depends on its
   sign, and rare contact spikes; labels are the signs of ex and ey, targets ex and ey in mm;
2. splits it 70/30 (840/360), stratified on the pair of labels, and writes data.csv and
   config.json to tools/out/compare-DATA-KERNEL/ (DATA: synthetic or signatures);
3. fits scikit-learn's GaussianProcessRegressor, GaussianProcessClassifier and
   RandomForestClassifier (inputs standardised on the training split) with fixed and with
   optimised hyper-parameters (an isotropic RBF kernel, or with --kernel ard one length scale per
   feature; the fixed-hyper-parameter checks always use per-feature length scales), timing the
   optimised fit + predict of both axes;
4. runs `cargo run --release -p pih-learn --example compare`, which does the same in Rust;
5. prints the agreement and writes tools/out/compare-DATA-KERNEL/summary.json.

Checks: with fixed hyper-parameters the GPR predictive mean and variance and the GPC latent mean
and variance agree to 1e-6, the class probabilities to 1e-3; with optimised hyper-parameters the
test accuracy is within 0.5 percentage points and the RMSE within 5 %; the forest importances
rank the features the same way. Exit status 1 if any check fails.
"""

import argparse
import json
import os
import subprocess
import sys
import time
import warnings

# --speed compares one thread with one thread: the BLAS thread counts must be set before numpy is
# first imported (here, and in the re-run inside tools/.venv, which inherits them).
if "--speed" in sys.argv:
    for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
        os.environ[_v] = "1"

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
VENV = os.path.join(HERE, ".venv")
FEATURES = ["fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"]


def ensure_venv():
    """Re-runs this script inside tools/.venv, creating it with numpy and scikit-learn first."""
    if os.path.realpath(sys.prefix) == os.path.realpath(VENV):
        return
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
        subprocess.check_call([py, "-m", "pip", "install", "-q", "numpy", "scikit-learn", "threadpoolctl"])
    os.execv(py, [py, os.path.abspath(__file__)] + sys.argv[1:])


def generate(rng, n):
    """Synthetic signatures: returns (X n x 6, ex, ey) with ex, ey in mm."""
    import numpy as np

    ex = rng.uniform(-3.0, 3.0, n)
    ey = rng.uniform(-3.0, 3.0, n)
    sx, sy = np.tanh(ex / 1.2), np.tanh(ey / 1.2)
    # Lateral contact forces push the peg back towards the hole, saturating once the tip rests on
    # the chamfer; each axis couples weakly into the other (tilt of the compliant wrist).
    fx = -4.0 * sx + 0.8 * sy * np.abs(sx) + 0.35 * np.sin(1.3 * ey) + rng.normal(0, 0.55, n)
    fy = -4.0 * sy - 1.6 * sx + rng.normal(0, 0.9, n)
    # Normal force: about the commanded 20 N, a little higher far from the hole, a slight
    # asymmetry in ex (a chamfer that is not quite round).
    fz = 20.0 + 0.5 * (np.abs(ex) + np.abs(ey)) + 0.2 * sx + rng.normal(0, 0.8, n)
    # Moments about the sensor, 0.1 m above the tip: lateral force times lever, plus the
    # contact point's offset times the normal force.
    mx = 0.1 * fy + 0.004 * ey * fz / 20.0 + rng.normal(0, 0.08, n)
    my = -0.1 * fx - 0.03 * sx + rng.normal(0, 0.08, n)
    mz = 0.002 * sx * sy + rng.normal(0, 0.01, n)
    X = np.column_stack([fx, fy, fz, mx, my, mz])
    # Rare contact spikes (2 %): a stick-slip event adds a burst to the normal force and moments.
    spike = rng.random(n) < 0.02
    X[spike, 2] += rng.uniform(10.0, 40.0, spike.sum())
    X[spike, 3] += rng.normal(0, 0.5, spike.sum())
    X[spike, 4] += rng.normal(0, 0.5, spike.sum())
    return X, ex, ey


def read_signatures(path):
    """The settled signatures of a collection: (X n x 6, ex, ey) with ex, ey in mm."""
    import csv

    import numpy as np

    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["inserted"] == "false" and r["converged"] == "true":
                rows.append([float(r[c]) for c in FEATURES + ["ex_mm", "ey_mm"]])
    a = np.array(rows)
    return a[:, :6], a[:, 6], a[:, 7]


def stats(a, b):
    import numpy as np

    a, b = np.asarray(a, float), np.asarray(b, float)
    d = np.abs(a - b)
    return {"max_abs": float(d.max()), "max_rel": float((d / np.maximum(np.abs(b), 1e-12)).max())}


def grid(out, Xtr, Xte, E, c_rbf, noise_bounds, seed):
    """scikit-learn's simple configurations against our default model, on one split."""
    import numpy as np
    from sklearn.gaussian_process import GaussianProcessClassifier, GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import WhiteKernel
    from sklearn.preprocessing import QuantileTransformer, StandardScaler

    rows = []
    for kernel in ["iso", "ard"]:
        ls = 1.0 if kernel == "iso" else np.ones(Xtr.shape[1])
        for scaling in ["standard", "quantile"]:
            t0 = time.perf_counter()
            if scaling == "standard":
                sc = StandardScaler().fit(Xtr)
            else:
                sc = QuantileTransformer(output_distribution="normal",
                                         n_quantiles=min(1000, len(Xtr))).fit(Xtr)
            ztr, zte = sc.transform(Xtr), sc.transform(Xte)
            row = {"kernel": kernel, "scaling": scaling}
            for axis, (etr, ete) in E.items():
                c = GaussianProcessClassifier(c_rbf(1.0, ls, False), random_state=seed).fit(ztr, etr > 0)
                row[f"accuracy_{axis}"] = float(np.mean(c.predict(zte) == (ete > 0)))
                r = GaussianProcessRegressor(
                    c_rbf(1.0, ls, False) + WhiteKernel(0.1, noise_bounds),
                    normalize_y=True, alpha=1e-10, random_state=seed).fit(ztr, etr)
                row[f"rmse_{axis}_mm"] = float(np.sqrt(np.mean((r.predict(zte) - ete) ** 2)))
            row["fit_s"] = time.perf_counter() - t0
            rows.append(row)
            print(f"sklearn {kernel:3} {scaling:8}: accuracy {row['accuracy_x']:.3f} / {row['accuracy_y']:.3f}, "
                  f"rmse {row['rmse_x_mm']:.3f} / {row['rmse_y_mm']:.3f} mm ({row['fit_s']:.0f} s)", flush=True)
    subprocess.check_call(["cargo", "build", "--release", "-q", "-p", "pih-learn", "--example", "default_model"], cwd=ROOT)
    exe = os.path.join(ROOT, "target", "release", "examples", "default_model")
    subprocess.check_call([exe, out], cwd=ROOT)
    with open(os.path.join(out, "rust_default.json")) as f:
        ours = json.load(f)
    ours_row = {"kernel": "auto", "scaling": "auto", "accuracy_x": ours["x"]["accuracy"],
                "accuracy_y": ours["y"]["accuracy"], "rmse_x_mm": ours["x"]["rmse_mm"],
                "rmse_y_mm": ours["y"]["rmse_mm"], "fit_s": ours["fit_s"], "chosen": ours["chosen"]}
    print(f"pih default (auto): accuracy {ours_row['accuracy_x']:.3f} / {ours_row['accuracy_y']:.3f}, "
          f"rmse {ours_row['rmse_x_mm']:.3f} / {ours_row['rmse_y_mm']:.3f} mm ({ours_row['fit_s']:.1f} s)")
    best_rmse = min(r["rmse_x_mm"] + r["rmse_y_mm"] for r in rows)
    best_acc = max(r["accuracy_x"] + r["accuracy_y"] for r in rows)
    ok_rmse = ours_row["rmse_x_mm"] + ours_row["rmse_y_mm"] <= best_rmse * 1.0 + 1e-12
    ok_acc = ours_row["accuracy_x"] + ours_row["accuracy_y"] >= best_acc - 1e-12
    print(f"default at least as good as the best scikit-learn configuration: "
          f"rmse (sum of axes) {'yes' if ok_rmse else 'NO'}, accuracy (sum) {'yes' if ok_acc else 'NO'}")
    with open(os.path.join(out, "grid.json"), "w") as f:
        json.dump({"schema_version": 1, "sklearn": rows, "pih_default": ours_row,
                   "load_average_end": os.getloadavg()[0]}, f, indent=1)
    return 0 if ok_rmse and ok_acc else 1


def speed(out, Xtr, E, c_rbf, noise_bounds, seed, fixed_gpr, fixed_gpc, evals, repeat):
    """One thread each: time per log-marginal-likelihood evaluation with gradient at fixed
    hyper-parameters, and end-to-end fits with the same number of restarts; writes speed.json."""
    import numpy as np
    from sklearn.gaussian_process import GaussianProcessClassifier, GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import WhiteKernel
    from sklearn.preprocessing import StandardScaler
    from threadpoolctl import threadpool_info

    blas = [(i.get("internal_api"), i.get("num_threads")) for i in threadpool_info()]
    print(f"BLAS thread pools: {blas}", flush=True)
    assert all(t == 1 for _, t in blas), "numpy must run on one thread"
    subprocess.check_call(["cargo", "build", "--release", "-q", "-p", "pih-learn", "--example", "speed"], cwd=ROOT)
    exe = os.path.join(ROOT, "target", "release", "examples", "speed")
    subprocess.check_call([exe, out, "--evals", str(evals), "--repeat", str(max(3, repeat))], cwd=ROOT,
                          env=dict(os.environ, RAYON_NUM_THREADS="1"))
    with open(os.path.join(out, "rust_speed.json")) as f:
        ours = json.load(f)

    z = StandardScaler().fit_transform(Xtr)
    etr = E["x"][0]
    labels = etr > 0

    def median_time(f, k):
        f()
        ts = []
        for _ in range(k):
            t = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t)
        return float(np.median(ts))

    result = {"schema_version": 1, "threads": 1, "n_train": int(len(etr)), "evals": evals, "repeat": repeat,
              "load_average_start": os.getloadavg()[0], "pih": ours,
              "sklearn": {"per_evaluation": {}, "fits": []}}
    path = os.path.join(out, "speed.json")

    def save():
        result["load_average_end"] = os.getloadavg()[0]
        with open(path, "w") as f:
            json.dump(result, f, indent=1)

    for kernel in ["iso", "ard"]:
        lr = fixed_gpr["length_scales"] if kernel == "ard" else fixed_gpr["length_scales"][0]
        lc = fixed_gpc["length_scales"] if kernel == "ard" else fixed_gpc["length_scales"][0]
        gpr = GaussianProcessRegressor(
            c_rbf(fixed_gpr["signal_variance"], lr, False) + WhiteKernel(fixed_gpr["noise_variance"], noise_bounds),
            optimizer=None, normalize_y=True, alpha=1e-10).fit(z, etr)
        th = gpr.kernel_.theta
        t_gpr = median_time(lambda: gpr.log_marginal_likelihood(th, eval_gradient=True), evals)
        gpc = GaussianProcessClassifier(c_rbf(fixed_gpc["signal_variance"], lc, False), optimizer=None).fit(z, labels)
        be = gpc.base_estimator_
        tc = be.kernel_.theta
        t_gpc = median_time(lambda: be.log_marginal_likelihood(tc, eval_gradient=True), evals)
        result["sklearn"]["per_evaluation"][kernel] = {
            "gpr_s": t_gpr, "gpc_s": t_gpc,
            "gpr_lml": float(gpr.log_marginal_likelihood(th)), "gpc_lml": float(be.log_marginal_likelihood(tc))}
        o = ours["per_evaluation"][kernel]
        print(f"{kernel}: per evaluation GPR {t_gpr * 1e3:.1f} ms against ours {o['gpr_s'] * 1e3:.1f} ms "
              f"({t_gpr / o['gpr_s']:.1f}x), GPC {t_gpc * 1e3:.1f} ms against {o['gpc_s'] * 1e3:.1f} ms "
              f"({t_gpc / o['gpc_s']:.1f}x)", flush=True)
        save()
    for restarts in [0, 2]:
        for kernel in ["iso", "ard"]:
            ls = 1.0 if kernel == "iso" else np.ones(z.shape[1])
            row = {"kernel": kernel, "restarts": restarts}
            for model in ["gpr", "gpc"]:
                ts = []
                for _ in range(repeat):
                    t = time.perf_counter()
                    if model == "gpr":
                        m = GaussianProcessRegressor(
                            c_rbf(1.0, ls, False) + WhiteKernel(0.1, noise_bounds), normalize_y=True,
                            alpha=1e-10, n_restarts_optimizer=restarts, random_state=seed).fit(z, etr)
                    else:
                        m = GaussianProcessClassifier(
                            c_rbf(1.0, ls, False), n_restarts_optimizer=restarts, random_state=seed).fit(z, labels)
                    ts.append(time.perf_counter() - t)
                row[f"{model}_fit_s"] = float(np.median(ts))
                row[f"{model}_lml"] = float(m.log_marginal_likelihood_value_)
                o = next(f for f in ours["fits"] if f["kernel"] == kernel and f["restarts"] == restarts)
                print(f"{kernel}, {restarts} restarts: {model.upper()} fit {row[f'{model}_fit_s']:.2f} s "
                      f"(lml {row[f'{model}_lml']:.2f}) against ours {o[f'{model}_fit_s']:.2f} s "
                      f"(lml {o[f'{model}_lml']:.2f})", flush=True)
            result["sklearn"]["fits"].append(row)
            save()
    print(f"wrote {path}")
    return 0


def main():
    ensure_venv()
    ap = argparse.ArgumentParser(description="Compare pih-learn with scikit-learn.")
    ap.add_argument("--kernel", choices=["iso", "ard"], default="iso",
                    help="kernel of the optimised fits: one length scale, or one per feature")
    ap.add_argument("--starts", choices=["same", "own"], default="same",
                    help="restart points of the Rust search: scikit-learn's (same work on both sides, "
                         "the fair timing) or its own seeded draws")
    ap.add_argument("--repeat", type=int, default=1,
                    help="timed repetitions of the optimised fits on each side; medians are reported")
    ap.add_argument("--grid", action="store_true",
                    help="instead of the agreement checks: scikit-learn's four simple configurations "
                         "(isotropic or ARD kernel, standard or quantile-normal scaling) against "
                         "pih train's default model on the same split; writes grid.json")
    ap.add_argument("--speed", action="store_true",
                    help="instead of the agreement checks: one thread on both sides, time per log "
                         "marginal likelihood evaluation with gradient (GPR, GPC; isotropic, ARD) and "
                         "end-to-end fits with 0 and 2 restarts on the x-axis training rows; writes "
                         "tools/out/compare-speed/speed.json")
    ap.add_argument("--evals", type=int, default=20,
                    help="--speed: timed evaluations per case (median reported)")
    ap.add_argument("--signatures", metavar="CSV",
                    help="use a collection's signatures.csv (pih collect) instead of synthetic data: "
                         "the episodes that did not insert and converged")
    args = ap.parse_args()
    tag = "signatures" if args.signatures else "synthetic"
    OUT = os.path.join(HERE, "out", f"compare-{tag}-{'grid' if args.grid else args.kernel}")
    if args.speed:
        OUT = os.path.join(HERE, "out", "compare-speed")
    import numpy as np
    import sklearn
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.gaussian_process import GaussianProcessClassifier, GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.model_selection import train_test_split
    from sklearn.preprocessing import StandardScaler
    from sklearn.exceptions import ConvergenceWarning
    from threadpoolctl import threadpool_info

    # Under ARD the length scales of uninformative features run to their upper bound; sklearn
    # warns each time. Expected here, and the same happens in Rust.
    warnings.filterwarnings("ignore", category=ConvergenceWarning)

    start_ls = 1.0 if args.kernel == "iso" else np.ones(6)

    seed = 0
    n = 1200
    n_restarts = 2
    trees = 500
    sv_bounds, ls_bounds, noise_bounds = (1e-3, 1e3), (1e-2, 1e3), (1e-5, 1e1)
    fixed_gpr = {"signal_variance": 1.5, "length_scales": [1.2, 1.5, 3.0, 2.0, 1.0, 4.0], "noise_variance": 0.05}
    fixed_gpc = {"signal_variance": 4.0, "length_scales": [1.5, 2.0, 3.0, 2.5, 1.2, 4.0]}

    os.makedirs(OUT, exist_ok=True)
    rng = np.random.default_rng(seed)
    if args.signatures:
        X, ex, ey = read_signatures(args.signatures)
        n = len(ex)
    else:
        X, ex, ey = generate(rng, n)
    strata = 2 * (ex > 0) + (ey > 0)
    idx_train, idx_test = train_test_split(np.arange(n), test_size=0.3, stratify=strata, random_state=seed)
    is_test = np.zeros(n, int)
    is_test[idx_test] = 1
    with open(os.path.join(OUT, "data.csv"), "w") as f:
        f.write(",".join(FEATURES + ["ex_mm", "ey_mm", "split"]) + "\n")
        for i in range(n):
            f.write(",".join(repr(float(v)) for v in list(X[i]) + [ex[i], ey[i]]) + f",{is_test[i]}\n")
    tr, te = np.sort(idx_train), np.sort(idx_test)
    Xtr, Xte = X[tr], X[te]
    E = {"x": (ex[tr], ex[te]), "y": (ey[tr], ey[te])}

    blas = [(i.get("internal_api"), i.get("architecture"), i.get("num_threads")) for i in threadpool_info()]
    print(f"scikit-learn {sklearn.__version__}, numpy {np.__version__}, BLAS {blas}")
    # Timings are only comparable on an otherwise idle machine: the load is printed before and
    # after, so that a run disturbed by other work shows it.
    load_start = os.getloadavg()
    print(f"load average at start: {load_start[0]:.2f} (1 min), cpus {os.cpu_count()}", flush=True)
    print(f"optimised kernel: {args.kernel}; Rust restarts from {'the same points as' if args.starts == 'same' else 'other points than'} scikit-learn")
    print(f"data: {n} rows, {len(tr)} train / {len(te)} test, {int((X[:, 2] > 35).sum())} with fz spikes")

    def c_rbf(sv, ls, fixed):
        b = "fixed" if fixed else sv_bounds
        lb = "fixed" if fixed else ls_bounds
        return ConstantKernel(sv, b) * RBF(np.array(ls, float) if np.ndim(ls) else float(ls), lb)

    if args.grid:
        return grid(OUT, Xtr, Xte, E, c_rbf, noise_bounds, seed)
    if args.speed:
        return speed(OUT, Xtr, E, c_rbf, noise_bounds, seed, fixed_gpr, fixed_gpc, args.evals, args.repeat)

    # Fixed hyper-parameters (x axis).
    sc = StandardScaler().fit(Xtr)
    Ztr, Zte = sc.transform(Xtr), sc.transform(Xte)
    k = c_rbf(fixed_gpr["signal_variance"], fixed_gpr["length_scales"], True) + WhiteKernel(
        fixed_gpr["noise_variance"], "fixed"
    )
    gpr = GaussianProcessRegressor(k, optimizer=None, normalize_y=True, alpha=1e-10).fit(Ztr, E["x"][0])
    m, s = gpr.predict(Zte, return_std=True)
    gpc = GaussianProcessClassifier(
        c_rbf(fixed_gpc["signal_variance"], fixed_gpc["length_scales"], True), optimizer=None
    ).fit(Ztr, E["x"][0] > 0)
    lm, lv = gpc.latent_mean_and_variance(Zte)
    sk_fixed = {
        "gpr_mean": m, "gpr_variance": s**2, "gpr_lml": gpr.log_marginal_likelihood_value_,
        "gpc_latent_mean": lm, "gpc_latent_variance": lv, "gpc_proba": gpc.predict_proba(Zte)[:, 1],
        "gpc_lml": gpc.log_marginal_likelihood_value_,
    }

    def fit_axis(etr, ete):
        """Optimised GPC and GPR of one axis as the training command would fit them, timed."""
        t0 = time.perf_counter()
        scaler = StandardScaler().fit(Xtr)
        ztr, zte = scaler.transform(Xtr), scaler.transform(Xte)
        c = GaussianProcessClassifier(
            c_rbf(1.0, start_ls, False), n_restarts_optimizer=n_restarts, random_state=seed
        ).fit(ztr, etr > 0)
        t1 = time.perf_counter()
        proba = c.predict_proba(zte)[:, 1]
        pred = c.predict(zte)
        t2 = time.perf_counter()
        r = GaussianProcessRegressor(
            c_rbf(1.0, start_ls, False) + WhiteKernel(0.1, noise_bounds),
            normalize_y=True, alpha=1e-10, n_restarts_optimizer=n_restarts, random_state=seed,
        ).fit(ztr, etr)
        t3 = time.perf_counter()
        rm, _ = r.predict(zte, return_std=True)
        t4 = time.perf_counter()
        entry = {
            "gpc": {"theta": list(c.kernel_.theta), "lml": c.log_marginal_likelihood_value_,
                    "accuracy": float(np.mean(pred == (ete > 0))), "proba": proba},
            "gpr": {"theta": list(r.kernel_.theta), "lml": r.log_marginal_likelihood_value_,
                    "rmse_mm": float(np.sqrt(np.mean((rm - ete) ** 2))),
                    "direction_accuracy": float(np.mean((rm > 0) == (ete > 0))), "mean": rm},
        }
        return entry, (c, r), {"gpc_fit": t1 - t0, "gpc_predict": t2 - t1, "gpr_fit": t3 - t2, "gpr_predict": t4 - t3}

    # Optimised hyper-parameters, both axes, timed; medians over repetitions (the fits are
    # deterministic, only the times vary).
    sk_opt, sk_theta, sk_models, times, totals = {}, {}, {}, {}, []
    for _ in range(max(1, args.repeat)):
        total = 0.0
        for axis, (etr, ete) in E.items():
            sk_opt[axis], sk_models[axis], t = fit_axis(etr, ete)
            for key, v in t.items():
                times.setdefault((axis, key), []).append(v)
            total += sum(t.values())
            print(f"sklearn {axis}: GPC fit {t['gpc_fit']:.1f} s, GPR fit {t['gpr_fit']:.1f} s", flush=True)
        totals.append(total)
    total = float(np.median(totals))
    for axis in E:
        sk_theta[f"gpc_{axis}"] = sk_opt[axis]["gpc"]["theta"]
        sk_theta[f"gpr_{axis}"] = sk_opt[axis]["gpr"]["theta"]
        for model in ["gpc", "gpr"]:
            sk_opt[axis][model]["fit_s"] = float(np.median(times[(axis, f"{model}_fit")]))
            sk_opt[axis][model]["predict_s"] = float(np.median(times[(axis, f"{model}_predict")]))

    sk_forest = {}
    for axis, (etr, ete) in E.items():
        t0 = time.perf_counter()
        f = RandomForestClassifier(n_estimators=trees, max_features="sqrt", random_state=seed).fit(Xtr, etr > 0)
        fit_s = time.perf_counter() - t0
        per_tree = np.array([t.feature_importances_ for t in f.estimators_ if t.tree_.node_count > 1])
        sk_forest[axis] = {"mean": f.feature_importances_, "std": per_tree.std(axis=0),
                           "accuracy": float(np.mean(f.predict(Xte) == (ete > 0))), "fit_s": fit_s}

    # scikit-learn's restart points, drawn as its fit draws them: GPR uniform in the log bounds;
    # GPC (as of 1.9) exp() of such a draw, which L-BFGS-B then clips into the bounds.
    n_ls = 1 if args.kernel == "iso" else 6
    b_gpc = np.log(np.array([sv_bounds] + [ls_bounds] * n_ls))
    b_gpr = np.log(np.array([sv_bounds] + [ls_bounds] * n_ls + [noise_bounds]))
    rs_gpc, rs_gpr = np.random.RandomState(seed), np.random.RandomState(seed)
    sk_starts = {
        "gpc": [np.exp(rs_gpc.uniform(b_gpc[:, 0], b_gpc[:, 1])).tolist() for _ in range(n_restarts)],
        "gpr": [rs_gpr.uniform(b_gpr[:, 0], b_gpr[:, 1]).tolist() for _ in range(n_restarts)],
    }

    config = {
        "fixed_gpr": fixed_gpr, "fixed_gpc": fixed_gpc, "n_restarts": n_restarts, "seed": seed,
        "signal_variance_bounds": sv_bounds, "length_scale_bounds": ls_bounds, "noise_bounds": noise_bounds,
        "forest_trees": trees, "sklearn_theta": sk_theta, "optimised_kernel": args.kernel,
        "repeat": max(1, args.repeat),
        "starts": sk_starts if args.starts == "same" else {},
    }
    with open(os.path.join(OUT, "config.json"), "w") as f:
        json.dump(config, f, indent=1)

    subprocess.check_call(["cargo", "build", "--release", "-q", "-p", "pih-learn", "--example", "compare"], cwd=ROOT)
    exe = os.path.join(ROOT, "target", "release", "examples", "compare")
    t0 = time.perf_counter()
    subprocess.check_call([exe, OUT], cwd=ROOT)
    rust_wall = time.perf_counter() - t0
    with open(os.path.join(OUT, "rust.json")) as f:
        rs = json.load(f)

    checks = []

    def check(name, ok, detail):
        checks.append({"check": name, "ok": bool(ok), "detail": detail})
        print(f"[{'ok' if ok else 'FAIL'}] {name}: {detail}")

    print("\n== fixed hyper-parameters (x axis) ==")
    rf = rs["fixed"]
    for key, tol, kind in [
        ("gpr_mean", 1e-6, "max_abs"), ("gpr_variance", 1e-6, "max_abs"),
        ("gpc_latent_mean", 1e-6, "max_abs"), ("gpc_latent_variance", 1e-6, "max_abs"),
        ("gpc_proba", 1e-3, "max_abs"),
    ]:
        st = stats(rf[key], sk_fixed[key])
        check(f"fixed {key}", st[kind] <= tol, f"max |diff| {st['max_abs']:.2e}, max rel {st['max_rel']:.2e} (tol {tol:g})")
    for key in ["gpr_lml", "gpc_lml"]:
        d = abs(rf[key] - sk_fixed[key])
        check(f"fixed {key}", d <= 1e-6 * abs(sk_fixed[key]), f"rust {rf[key]:.10f} sklearn {sk_fixed[key]:.10f}")

    print("\n== optimised hyper-parameters ==")
    for axis in E:
        ro, so = rs["optimised"][axis], sk_opt[axis]
        c_sk, r_sk = sk_models[axis]
        acc_r, acc_s = ro["gpc"]["accuracy"], so["gpc"]["accuracy"]
        check(f"{axis} GPC accuracy", abs(acc_r - acc_s) <= 0.005 + 1e-12, f"rust {acc_r:.4f} sklearn {acc_s:.4f}")
        rm_r, rm_s = ro["gpr"]["rmse_mm"], so["gpr"]["rmse_mm"]
        check(f"{axis} GPR RMSE", abs(rm_r - rm_s) <= 0.05 * rm_s, f"rust {rm_r:.4f} mm sklearn {rm_s:.4f} mm")
        for model, sk in [("gpc", c_sk), ("gpr", r_sk)]:
            lml_sk_at_ours = float(sk.log_marginal_likelihood(np.array(ro[model]["theta"])))
            print(
                f"    {axis} {model}: LML rust {ro[model]['lml']:.4f} (sklearn's LML there {lml_sk_at_ours:.4f}); "
                f"sklearn {so[model]['lml']:.4f} (rust's LML there {ro[model]['lml_at_sklearn_theta']:.4f})"
            )
            print(f"      theta rust    {np.round(ro[model]['theta'], 3).tolist()}")
            print(f"      theta sklearn {np.round(so[model]['theta'], 3).tolist()}")
        dp = stats(ro["gpc"]["proba"], so["gpc"]["proba"])["max_abs"]
        dm = stats(ro["gpr"]["mean"], so["gpr"]["mean"])["max_abs"]
        print(f"    {axis} test predictions: max |p_rust - p_sklearn| {dp:.1e}, max |mean_rust - mean_sklearn| {dm:.1e} mm")
        print(f"    {axis} GPR direction accuracy: rust {ro['gpr']['direction_accuracy']:.4f} "
              f"sklearn {so['gpr']['direction_accuracy']:.4f}")
        print(f"    {axis} robust scaling (rust): accuracy {rs['robust_scaling'][axis]['accuracy']:.4f}, "
              f"RMSE {rs['robust_scaling'][axis]['rmse_mm']:.4f} mm")

    print("\n== forest importances (mean ± std over trees) ==")
    for axis in E:
        fr, fs = rs["forest"][axis], sk_forest[axis]
        rank_r = list(np.argsort(-np.array(fr["mean"])))
        rank_s = list(np.argsort(-np.array(fs["mean"])))
        names = lambda r: " > ".join(FEATURES[i].split("_")[0] for i in r)
        for i, nm in enumerate(FEATURES):
            print(f"    {axis} {nm:6s} rust {fr['mean'][i]:.4f} ± {fr['std'][i]:.4f}   "
                  f"sklearn {fs['mean'][i]:.4f} ± {fs['std'][i]:.4f}")
        # Two forests grown from different random streams differ by their Monte Carlo error, about
        # std / sqrt(trees) per feature: a pair ranked differently counts as a disagreement only
        # if both sides tell the two features apart by more than twice that error.
        se_r = np.array(fr["std"]) / np.sqrt(trees)
        se_s = np.array(fs["std"]) / np.sqrt(trees)
        pos_r = {f: k for k, f in enumerate(rank_r)}
        pos_s = {f: k for k, f in enumerate(rank_s)}
        swapped = []
        for a in range(len(FEATURES)):
            for b in range(len(FEATURES)):
                if pos_r[a] < pos_r[b] and pos_s[a] > pos_s[b]:
                    dr = abs(fr["mean"][a] - fr["mean"][b]) / np.hypot(se_r[a], se_r[b])
                    ds = abs(fs["mean"][a] - fs["mean"][b]) / np.hypot(se_s[a], se_s[b])
                    swapped.append((FEATURES[a], FEATURES[b], dr, ds))
        resolved = [w for w in swapped if w[2] > 2.0 and w[3] > 2.0]
        ties = "; ".join(f"{a}/{b} apart by {dr:.1f} and {ds:.1f} standard errors" for a, b, dr, ds in swapped)
        check(f"{axis} importance ranking", not resolved,
              f"rust {names(rank_r)}; sklearn {names(rank_s)}" + (f" (swapped within noise: {ties})" if swapped else ""))
        print(f"    {axis} forest accuracy rust {fr['accuracy']:.4f} sklearn {fs['accuracy']:.4f}")

    print(f"\n== time: fit + predict, {len(idx_train)} train / {len(idx_test)} test, GPC + GPR for both axes, optimised ==")
    t_r = rs["total_fit_predict_s"]
    for axis in E:
        for model in ["gpc", "gpr"]:
            r, s_ = rs["optimised"][axis][model], sk_opt[axis][model]
            tr_, ts_ = r["fit_s"] + r["predict_s"], s_["fit_s"] + s_["predict_s"]
            print(f"    {axis} {model}: rust {tr_:.2f} s ({r['evaluations']} likelihood evaluations), "
                  f"sklearn {ts_:.2f} s, ratio {ts_ / tr_:.1f}x")
    print(f"    total: rust {t_r:.2f} s ({rs['threads']} threads), sklearn {total:.2f} s; "
          f"sklearn / rust = {total / t_r:.1f}x (medians of {max(1, args.repeat)}; "
          f"rust {np.round(rs['total_fit_predict_s_per_repeat'], 2).tolist()}, sklearn {np.round(totals, 2).tolist()})")

    load_end = os.getloadavg()
    print(f"load average at end: {load_end[0]:.2f} (1 min), {load_end[1]:.2f} (5 min)")
    summary = {
        "schema_version": 1, "optimised_kernel": args.kernel, "starts": args.starts, "sklearn_version": sklearn.__version__, "numpy_version": np.__version__,
        "blas": blas, "checks": checks, "time_rust_s": t_r, "time_sklearn_s": total,
        "time_rust_s_per_repeat": rs["total_fit_predict_s_per_repeat"], "time_sklearn_s_per_repeat": totals,
        "speedup": total / t_r, "rust_process_wall_s": rust_wall,
        "load_average_start": load_start, "load_average_end": load_end,
        "optimised": {a: {"rust": {m: {k: v for k, v in rs["optimised"][a][m].items() if k not in ("proba", "mean")}
                                   for m in ["gpc", "gpr"]},
                          "sklearn": {m: {k: v for k, v in sk_opt[a][m].items() if k not in ("proba", "mean")}
                                      for m in ["gpc", "gpr"]}} for a in E},
        "forest": {a: {"rust": rs["forest"][a], "sklearn": {k: np.asarray(v).tolist() if k in ("mean", "std") else v
                                                          for k, v in sk_forest[a].items()}} for a in E},
        "robust_scaling_rust": rs["robust_scaling"],
    }
    with open(os.path.join(OUT, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1, default=float)
    failed = [c["check"] for c in checks if not c["ok"]]
    print(f"\n{len(checks) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
