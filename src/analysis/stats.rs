//! Small statistics helpers: means, spreads, standard errors, Pearson and Spearman correlation,
//! rank bins. Non-finite values are the caller's to filter; these functions take clean slices.

/// Mean (NaN for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Population standard deviation (NaN for an empty slice).
pub fn sd(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// Standard error of the mean, sample sd / √n (NaN below two values).
pub fn sem(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 2 {
        return f64::NAN;
    }
    let m = mean(x);
    let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// Pearson correlation coefficient; NaN when fewer than 3 pairs or a constant variable.
pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len());
    let n = x.len();
    if n < 3 {
        return f64::NAN;
    }
    let (mx, my) = (mean(x), mean(y));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

/// Ranks 1..n with ties given their average rank.
pub fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut k = 0;
    while k < idx.len() {
        let mut l = k;
        while l + 1 < idx.len() && x[idx[l + 1]] == x[idx[k]] {
            l += 1;
        }
        let avg = 0.5 * (k + l) as f64 + 1.0;
        for &i in &idx[k..=l] {
            r[i] = avg;
        }
        k = l + 1;
    }
    r
}

/// Spearman rank correlation (Pearson of the tie-averaged ranks).
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    pearson(&ranks(x), &ranks(y))
}

/// The significance threshold used throughout: |r| > 2/√N (about 95 % for uncorrelated data).
pub fn significance_threshold(n: usize) -> f64 {
    if n == 0 {
        f64::INFINITY
    } else {
        2.0 / (n as f64).sqrt()
    }
}

/// Splits indices 0..x.len() into `bins` groups of (nearly) equal size by rank of `x`
/// (quantile bins; ties are split by index so every bin has its share).
pub fn quantile_bins(x: &[f64], bins: usize) -> Vec<Vec<usize>> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]).then(a.cmp(&b)));
    let n = idx.len();
    (0..bins)
        .map(|b| idx[b * n / bins..(b + 1) * n / bins].to_vec())
        .collect()
}

/// Mean, sample sd and standard error of a group.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub n: usize,
    pub mean: f64,
    pub sd: f64,
    pub sem: f64,
}

pub fn moments(x: &[f64]) -> Moments {
    Moments {
        n: x.len(),
        mean: mean(x),
        sd: sd(x),
        sem: sem(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_correlations_of_known_sets() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(mean(&x), 2.5);
        assert!((sd(&x) - 1.25f64.sqrt()).abs() < 1e-12);
        let y = [2.0, 4.0, 6.0, 8.0];
        assert!((pearson(&x, &y) - 1.0).abs() < 1e-12);
        let z = [8.0, 1.0, 0.5, 0.1];
        assert!((spearman(&x, &z) + 1.0).abs() < 1e-12);
        assert!(pearson(&x, &[1.0; 4]).is_nan());
        assert_eq!(ranks(&[3.0, 1.0, 3.0]), vec![2.5, 1.0, 2.5]);
        let b = quantile_bins(&[5.0, 4.0, 3.0, 2.0, 1.0], 5);
        assert_eq!(b, vec![vec![4], vec![3], vec![2], vec![1], vec![0]]);
        assert!((significance_threshold(100) - 0.2).abs() < 1e-12);
    }
}
