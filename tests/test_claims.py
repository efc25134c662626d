"""The paper's claims table: each verdict follows the kit's evidence rule (every seed beats every seed)."""

from agn_lite.analysis.claims import paper_claims


def run(model, seed, acc, iou, loss, val_losses=(0.2, 0.1, 0.1)):
    accuracy = {f"{j:.2f}": acc for j in (0.25, 0.30, 0.35, 0.40, 0.45)}
    return {
        "model": model,
        "seed": seed,
        "accuracy": {"gt_centre": {"accuracy": accuracy, "mean_iou": iou}},
        "mean_train_loss": loss,
        "final_val_loss": val_losses[-1],
        "min_val_loss": min(val_losses),
    }


def results(agn, fcn, device="CPU: test"):
    runs = {f"agn_seed{i}": r for i, r in enumerate(agn)} | {f"fcn_seed{i}": r for i, r in enumerate(fcn)}
    return {"runs": runs, "speed": {"device": device, "models": {"agn": {"end_to_end_ms": 4.0}}}}


def verdicts(rows):
    return {r["claim"]: r["verdict"] for r in rows}


def test_every_seed_must_beat_every_seed():
    agn = [run("agn", s, a, 0.5, 0.2) for s, a in enumerate((0.98, 0.99, 0.98))]
    fcn = [run("fcn", s, a, 0.4, 0.3) for s, a in enumerate((0.90, 0.92, 0.91))]
    v = verdicts(paper_claims(results(agn, fcn)))
    assert v["attention beats the gate-less FCN (J > 0.25)"] == "supported (every seed)"
    assert v["the training loss decreases faster than without attention"] == "supported (every seed)"
    assert v["higher IoU than without attention"] == "supported (every seed)"
    assert v["AGN accuracy (%) at J > 0.25"] == "reached"  # mean 98.3 >= 97.8
    assert v["22 ms per frame (45.5 fps) on a GPU"].startswith("not comparable")
    overlapping = [run("fcn", s, a, 0.5, 0.2) for s, a in enumerate((0.97, 0.99, 0.90))]
    v = verdicts(paper_claims(results(agn, overlapping, device="cuda: H100")))
    assert v["attention beats the gate-less FCN (J > 0.25)"] == "within the spread"
    assert v["22 ms per frame (45.5 fps) on a GPU"] == "reached"


def test_levels_and_overfitting():
    agn = [run("agn", s, a, 0.5, 0.2, (0.2, 0.1, 0.15)) for s, a in enumerate((0.90, 0.96))]
    fcn = [run("fcn", s, 0.9, 0.5, 0.2) for s in range(2)]
    v = verdicts(paper_claims(results(agn, fcn)))
    assert v["AGN accuracy (%) at J > 0.25"] == "not reached"  # best seed 96 < 97.8
    assert v["not easy to overfit"] == "not supported"  # validation loss up 50% from its lowest
    one = verdicts(paper_claims(results(agn[:1], fcn[:1])))
    assert one["attention beats the gate-less FCN (J > 0.25)"] == "too few runs for a verdict"
